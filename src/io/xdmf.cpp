// The XDMF sidecar: XML that references the run file's datasets.
#include "tethersim/io/xdmf.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "io/hdf5_io.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/text.hpp"

namespace tethersim {
namespace {

std::string num(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.17g", x);
  return b;
}

/// Stored sample i of a dataset whose first axis is time: along its second
/// axis the first `count` entries, all of any further axis. The item's shape
/// is the slab's without the time axis: (count), or (count, 3).
std::string slab(const std::string& file, const std::string& path, const std::vector<hsize_t>& dims, size_t i,
                 size_t count, const char* indent) {
  std::string all, start = std::to_string(i), stride = "1", counts = "1", shape;
  for (size_t k = 0; k < dims.size(); ++k) {
    all += (k ? " " : "") + std::to_string(dims[k]);
    if (k == 0) continue;
    const std::string c = std::to_string(k == 1 ? count : dims[k]);
    start += " 0";
    stride += " 1";
    counts += " " + c;
    shape += (k > 1 ? " " : "") + c;
  }
  std::ostringstream x;
  x << indent << "<DataItem ItemType=\"HyperSlab\" Dimensions=\"" << shape << "\">\n"
    << indent << "  <DataItem Dimensions=\"3 " << dims.size() << "\" Format=\"XML\">" << start << "  " << stride
    << "  " << counts << "</DataItem>\n"
    << indent << "  <DataItem Dimensions=\"" << all << "\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">"
    << file << ":/" << path << "</DataItem>\n"
    << indent << "</DataItem>\n";
  return x.str();
}

}  // namespace

void write_xdmf(const std::string& run_h5, const std::string& xdmf_path, int stride) {
  if (stride < 1) throw InputError("--stride: expected a positive integer");
  std::error_code ec0;
  if (!std::filesystem::is_regular_file(run_h5, ec0))
    throw InputError(printable(run_h5) + ": no such run file (expected the HDF5 file of tethersim run -o)");
  std::vector<double> time, count;
  std::vector<hsize_t> node_dims, seg_dims, body_dims;
  try {
    h5::Handle f = h5::open_read(run_h5);
    time = h5::read_doubles(f.get(), "time");
    body_dims = h5::dataset_dims(f.get(), "platform/position");
    if (!h5::exists(f.get(), "tether/segments/count"))
      throw InputError(printable(run_h5) + ": a single-spring run (N = 1) has no beads for ParaView to draw; "
                       "run with tether.segments > 1");
    count = h5::read_doubles(f.get(), "tether/segments/count");
    node_dims = h5::dataset_dims(f.get(), "tether/nodes/position");
    seg_dims = h5::dataset_dims(f.get(), "tether/segments/tension");
  } catch (const RunError& e) {
    throw InputError(printable(run_h5) + ": not a tethersim run file (" + e.what() + ")");
  }
  // The sidecar names the run file relative to itself.
  const std::string file = std::filesystem::path(run_h5).filename().string();
  std::ostringstream x;
  x << "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"2.0\">\n <Domain>\n";
  // Line cells 0-1, 1-2, ... for each segment count that occurs.
  std::set<int> counts;
  for (size_t i = 0; i < count.size(); i += static_cast<size_t>(stride)) counts.insert(static_cast<int>(count[i]));
  for (int n : counts) {
    x << "  <DataItem Name=\"lines" << n << "\" Dimensions=\"" << n << " 2\" NumberType=\"Int\" Format=\"XML\">";
    for (int k = 0; k < n; ++k) x << (k ? " " : "") << k << " " << k + 1;
    x << "</DataItem>\n";
  }
  auto joined = [&](const char* body_path, const char* node_path, size_t i, int n, const char* indent) {
    std::ostringstream j;
    const std::string in(indent);
    // All beads absorbed (one live segment): the platform and the target only.
    j << in << "<DataItem ItemType=\"Function\" Function=\"" << (n > 1 ? "JOIN($0; $1; $2)" : "JOIN($0; $1)")
      << "\" Dimensions=\"" << n + 1 << " 3\">\n";
    j << slab(file, std::string("platform/") + body_path, body_dims, i, 3, (in + "  ").c_str());
    if (n > 1) j << slab(file, node_path, node_dims, i, static_cast<size_t>(n - 1), (in + "  ").c_str());
    j << slab(file, std::string("target/") + body_path, body_dims, i, 3, (in + "  ").c_str());
    j << in << "</DataItem>\n";
    return j.str();
  };
  x << "  <Grid Name=\"tether\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (size_t i = 0; i < time.size(); i += static_cast<size_t>(stride)) {
    const int n = static_cast<int>(count[i]);
    x << "   <Grid Name=\"t" << i << "\" GridType=\"Uniform\">\n    <Time Value=\"" << num(time[i]) << "\"/>\n"
      << "    <Topology TopologyType=\"Polyline\" NodesPerElement=\"2\" NumberOfElements=\"" << n << "\">\n"
      << "     <DataItem Reference=\"XML\">/Xdmf/Domain/DataItem[@Name=\"lines" << n << "\"]</DataItem>\n"
      << "    </Topology>\n    <Geometry GeometryType=\"XYZ\">\n"
      << joined("position", "tether/nodes/position", i, n, "     ") << "    </Geometry>\n"
      << "    <Attribute Name=\"tension\" AttributeType=\"Scalar\" Center=\"Cell\">\n"
      << slab(file, "tether/segments/tension", seg_dims, i, static_cast<size_t>(n), "     ") << "    </Attribute>\n"
      << "    <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">\n"
      << joined("velocity", "tether/nodes/velocity", i, n, "     ") << "    </Attribute>\n   </Grid>\n";
  }
  x << "  </Grid>\n  <Grid Name=\"bodies\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (size_t i = 0; i < time.size(); i += static_cast<size_t>(stride)) {
    x << "   <Grid Name=\"b" << i << "\" GridType=\"Uniform\">\n    <Time Value=\"" << num(time[i]) << "\"/>\n"
      << "    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"2\" NodesPerElement=\"1\"/>\n"
      << "    <Geometry GeometryType=\"XYZ\">\n"
      << "     <DataItem ItemType=\"Function\" Function=\"JOIN($0; $1)\" Dimensions=\"2 3\">\n"
      << slab(file, "platform/position", body_dims, i, 3, "      ")
      << slab(file, "target/position", body_dims, i, 3, "      ") << "     </DataItem>\n    </Geometry>\n   </Grid>\n";
  }
  x << "  </Grid>\n </Domain>\n</Xdmf>\n";
  const std::string tmp = xdmf_path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << x.str();
    out.flush();
    if (!out) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw RunError("cannot write " + printable(xdmf_path));
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, xdmf_path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw RunError("cannot write " + printable(xdmf_path) + ": " + ec.message());
  }
}

}  // namespace tethersim
