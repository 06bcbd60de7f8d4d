// The XDMF sidecar: XML that references the run file's datasets.
#include "tethersim/io/xdmf.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <vector>

#include "io/hdf5_io.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/text.hpp"

namespace fs = std::filesystem;

namespace tethersim {
namespace {

/// Text as XML character data: & < > " escaped.
std::string xml_escaped(const std::string& text) {
  std::string out;
  for (char ch : text) {
    switch (ch) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += ch;
    }
  }
  return out;
}

/// The sidecar's text, written to its temporary file as it is made: the XML
/// is never held whole (a 4e5-sample run makes a 1.4 GB sidecar).
class StreamedText {
 public:
  explicit StreamedText(h5::AtomicFile& out) : out_(out) { buf_.reserve(kFlushBytes + 4096); }
  StreamedText& operator<<(const std::string& s) {
    buf_ += s;
    if (buf_.size() >= kFlushBytes) flush();
    return *this;
  }
  StreamedText& operator<<(const char* s) { return *this << std::string(s); }
  StreamedText& operator<<(long long v) { return *this << std::to_string(v); }
  StreamedText& operator<<(int v) { return *this << std::to_string(v); }
  StreamedText& operator<<(size_t v) { return *this << std::to_string(v); }
  void flush() {
    out_.write(buf_.data(), buf_.size());
    buf_.clear();
  }

 private:
  static constexpr size_t kFlushBytes = 1u << 20;
  h5::AtomicFile& out_;
  std::string buf_;
};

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

void write_xdmf(const std::string& run_h5, const std::string& xdmf_path, int stride,
                const std::atomic<bool>* cancel) {
  if (stride < 1) throw InputError("--stride: expected a positive integer");
  check_input_regular_file(run_h5, "run file");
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
  if (count.size() != time.size() || body_dims.empty() || body_dims[0] != time.size())
    throw InputError(printable(run_h5) + ": not a tethersim run file (its series have different lengths)");
  // The sidecar names the run file relative to its own directory, escaped as XML text.
  const fs::path run_abs = fs::absolute(run_h5).lexically_normal();
  const fs::path side_dir = fs::absolute(xdmf_path).lexically_normal().parent_path();
  fs::path rel = run_abs.lexically_relative(side_dir);
  if (rel.empty()) rel = run_abs;
  const std::string file = xml_escaped(rel.string());
  h5::AtomicFile sink(xdmf_path);
  StreamedText x(sink);
  x << "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"2.0\">\n <Domain>\n";
  // Line cells 0-1, 1-2, ... for each segment count that occurs.
  std::set<int> counts;
  for (size_t i = 0; i < count.size(); i += static_cast<size_t>(stride)) {
    if (!(count[i] >= 1.0) || count[i] > static_cast<double>(seg_dims.size() > 1 ? seg_dims[1] : 0))
      throw InputError(printable(run_h5) + ": tether/segments/count[" + std::to_string(i) + "] = " + num(count[i]) +
                       " is not a segment count of the run file");
    counts.insert(static_cast<int>(count[i]));
  }
  for (int n : counts) {
    x << "  <DataItem Name=\"lines" << n << "\" Dimensions=\"" << n << " 2\" NumberType=\"Int\" Format=\"XML\">";
    for (int k = 0; k < n; ++k) x << (k ? " " : "") << k << " " << k + 1;
    x << "</DataItem>\n";
  }
  auto interrupted = [&] { return cancel && cancel->load(); };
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
    if (interrupted()) throw RunError("interrupted while writing '" + printable(xdmf_path) + "'; nothing written");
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
  x.flush();
  sink.commit(cancel);
}

}  // namespace tethersim
