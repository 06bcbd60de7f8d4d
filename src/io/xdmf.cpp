// The XDMF sidecar: XML that references the run file's datasets.
#include "tethersim/io/xdmf.hpp"

#include <array>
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

/// Record i of a dataset whose first axis is time: along its second
/// axis the first `count` entries, all of any further axis. The item is
/// the slab's values flattened, count times the further axes' sizes: ParaView's
/// XDMF reader sizes a hyperslab's values by the first of its dimensions alone
/// (a (7, 3) slab of bead positions read as 7 values), so the shape is left to
/// the item around it (the geometry's JOIN, a scalar per cell).
/// `first` is where along the second axis the slab begins.
std::string slab(const std::string& file, const std::string& path, const std::vector<hsize_t>& dims, size_t i,
                 size_t count, const char* indent, size_t first = 0) {
  std::string all, start = std::to_string(i), stride = "1", counts = "1";
  size_t values = 1;
  for (size_t k = 0; k < dims.size(); ++k) {
    all += (k ? " " : "") + std::to_string(dims[k]);
    if (k == 0) continue;
    const size_t c = k == 1 ? count : static_cast<size_t>(dims[k]);
    start += " " + std::to_string(k == 1 ? first : 0);
    stride += " 1";
    counts += " " + std::to_string(c);
    values *= c;
  }
  const std::string shape = std::to_string(values);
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

namespace {

/// What the sidecar needs of a run file: its times, segment counts and the
/// shapes of the series it points into.
struct RunShape {
  std::vector<double> time, count;
  std::vector<hsize_t> node_dims, seg_dims, body_dims;
  /// A rigid body's <body>/body_axes (nt, 3, 3), platform then target; empty for a point mass.
  std::array<std::vector<hsize_t>, 2> axes_dims;
};

constexpr std::array<const char*, 2> kBodyGroup = {"platform", "target"};

RunShape read_run_shape(const std::string& run_h5) {
  RunShape r;
  try {
    h5::Handle f = h5::open_read(run_h5);
    r.time = h5::read_doubles(f.get(), "time");
    r.body_dims = h5::dataset_dims(f.get(), "platform/position");
    if (!h5::exists(f.get(), "tether/segments/count"))
      throw InputError(printable(run_h5) + ": a single-spring run (N = 1) has no beads for ParaView to draw; "
                       "run with tether.segments > 1");
    r.count = h5::read_doubles(f.get(), "tether/segments/count");
    r.node_dims = h5::dataset_dims(f.get(), "tether/nodes/position");
    r.seg_dims = h5::dataset_dims(f.get(), "tether/segments/tension");
    for (size_t b = 0; b < 2; ++b)
      if (const std::string axes = std::string(kBodyGroup[b]) + "/body_axes"; h5::exists(f.get(), axes))
        r.axes_dims[b] = h5::dataset_dims(f.get(), axes);
  } catch (const RunError& e) {
    throw InputError(printable(run_h5) + ": not a tethersim run file (" + e.what() + ")");
  }
  bool axes_ok = true;
  for (const std::vector<hsize_t>& d : r.axes_dims)
    axes_ok = axes_ok && (d.empty() || (d.size() == 3 && d[0] == r.time.size() && d[1] == 3 && d[2] == 3));
  if (r.count.size() != r.time.size() || r.body_dims.empty() || r.body_dims[0] != r.time.size() || !axes_ok)
    throw InputError(printable(run_h5) + ": not a tethersim run file (its series have different lengths)");
  return r;
}

/// The segment counts of every stride-th sample, each checked against the file.
std::set<int> segment_counts(const RunShape& r, int stride, const std::string& run_h5) {
  std::set<int> counts;
  for (size_t i = 0; i < r.count.size(); i += static_cast<size_t>(stride)) {
    if (!(r.count[i] >= 1.0) || r.count[i] > static_cast<double>(r.seg_dims.size() > 1 ? r.seg_dims[1] : 0))
      throw InputError(printable(run_h5) + ": tether/segments/count[" + std::to_string(i) + "] = " + exact_number_text(r.count[i]) +
                       " is not a segment count of the run file");
    counts.insert(static_cast<int>(r.count[i]));
  }
  return counts;
}

/// The sidecar's XML for one run file (`file`: its name as the sidecar gives it).
class XdmfText {
 public:
  XdmfText(const RunShape& r, std::string file) : r_(r), file_(std::move(file)) {}

  /// Line cells 0-1, 1-2, ... for each segment count that occurs.
  void topologies(StreamedText& x, const std::set<int>& counts) const {
    for (int n : counts) {
      x << "  <DataItem Name=\"lines" << n << "\" Dimensions=\"" << n << " 2\" NumberType=\"Int\" Format=\"XML\">";
      for (int k = 0; k < n; ++k) x << (k ? " " : "") << k << " " << k + 1;
      x << "</DataItem>\n";
    }
  }

  /// Sample i of the tether: its polyline, the tension per segment, the velocity per node.
  void tether_grid(StreamedText& x, size_t i) const {
    const int n = static_cast<int>(r_.count[i]);
    x << "   <Grid Name=\"t" << i << "\" GridType=\"Uniform\">\n    <Time Value=\"" << exact_number_text(r_.time[i]) << "\"/>\n"
      << "    <Topology TopologyType=\"Polyline\" NodesPerElement=\"2\" NumberOfElements=\"" << n << "\">\n"
      << "     <DataItem Reference=\"XML\">/Xdmf/Domain/DataItem[@Name=\"lines" << n << "\"]</DataItem>\n"
      << "    </Topology>\n    <Geometry GeometryType=\"XYZ\">\n"
      << joined("position", "tether/nodes/position", i, n, "     ") << "    </Geometry>\n"
      << "    <Attribute Name=\"tension\" AttributeType=\"Scalar\" Center=\"Cell\">\n"
      << slab(file_, "tether/segments/tension", r_.seg_dims, i, static_cast<size_t>(n), "     ") << "    </Attribute>\n"
      << "    <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">\n"
      << joined("velocity", "tether/nodes/velocity", i, n, "     ") << "    </Attribute>\n   </Grid>\n";
  }

  /// Sample i of rigid body b: its centre of mass with its body axes as
  /// the vectors x_axis, y_axis, z_axis (for ParaView's Glyph filter).
  void axes_grid(StreamedText& x, size_t b, size_t i) const {
    const std::string g = kBodyGroup[b];
    x << "   <Grid Name=\"a" << i << "\" GridType=\"Uniform\">\n    <Time Value=\"" << exact_number_text(r_.time[i])
      << "\"/>\n    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"1\" NodesPerElement=\"1\"/>\n"
      << "    <Geometry GeometryType=\"XYZ\">\n"
      << slab(file_, g + "/position", r_.body_dims, i, 3, "     ") << "    </Geometry>\n";
    for (size_t k = 0; k < 3; ++k)
      x << "    <Attribute Name=\"" << std::string(1, "xyz"[k]) << "_axis\" AttributeType=\"Vector\" Center=\"Node\">\n"
        << slab(file_, g + "/body_axes", r_.axes_dims[b], i, 1, "     ", k) << "    </Attribute>\n";
    x << "   </Grid>\n";
  }

  /// Sample i of the two bodies, as points.
  void body_grid(StreamedText& x, size_t i) const {
    x << "   <Grid Name=\"b" << i << "\" GridType=\"Uniform\">\n    <Time Value=\"" << exact_number_text(r_.time[i]) << "\"/>\n"
      << "    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"2\" NodesPerElement=\"1\"/>\n"
      << "    <Geometry GeometryType=\"XYZ\">\n"
      << "     <DataItem ItemType=\"Function\" Function=\"JOIN($0; $1)\" Dimensions=\"2 3\">\n"
      << slab(file_, "platform/position", r_.body_dims, i, 3, "      ")
      << slab(file_, "target/position", r_.body_dims, i, 3, "      ") << "     </DataItem>\n    </Geometry>\n   </Grid>\n";
  }

 private:
  /// The platform, the n - 1 beads and the target of sample i, joined.
  std::string joined(const char* body_path, const char* node_path, size_t i, int n, const char* indent) const {
    std::ostringstream j;
    const std::string in(indent);
    // All beads absorbed (one live segment): the platform and the target only.
    j << in << "<DataItem ItemType=\"Function\" Function=\"" << (n > 1 ? "JOIN($0; $1; $2)" : "JOIN($0; $1)")
      << "\" Dimensions=\"" << n + 1 << " 3\">\n";
    // A rigid body holds the tether at its attachment point.
    auto end = [&](size_t b) {
      return std::string(kBodyGroup[b]) + (r_.axes_dims[b].empty() ? "/" : "/attachment_") + body_path;
    };
    j << slab(file_, end(0), r_.body_dims, i, 3, (in + "  ").c_str());
    if (n > 1) j << slab(file_, node_path, r_.node_dims, i, static_cast<size_t>(n - 1), (in + "  ").c_str());
    j << slab(file_, end(1), r_.body_dims, i, 3, (in + "  ").c_str());
    j << in << "</DataItem>\n";
    return j.str();
  }

  const RunShape& r_;
  std::string file_;
};

}  // namespace

void write_xdmf(const std::string& run_h5, const std::string& xdmf_path, int stride,
                const std::atomic<bool>* cancel) {
  if (stride < 1) throw InputError("--stride: expected a positive integer");
  check_input_regular_file(run_h5, "run file");
  const RunShape r = read_run_shape(run_h5);
  // The sidecar names the run file relative to its own directory, escaped as XML text.
  const fs::path run_abs = fs::absolute(run_h5).lexically_normal();
  const fs::path side_dir = fs::absolute(xdmf_path).lexically_normal().parent_path();
  fs::path rel = run_abs.lexically_relative(side_dir);
  if (rel.empty()) rel = run_abs;
  const XdmfText text(r, xml_escaped(rel.string()));
  h5::AtomicFile sink(xdmf_path);
  StreamedText x(sink);
  x << "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"2.0\">\n <Domain>\n";
  text.topologies(x, segment_counts(r, stride, run_h5));
  x << "  <Grid Name=\"tether\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (size_t i = 0; i < r.time.size(); i += static_cast<size_t>(stride)) {
    if (cancel && cancel->load()) throw RunError("interrupted while writing '" + printable(xdmf_path) + "'; nothing written");
    text.tether_grid(x, i);
  }
  x << "  </Grid>\n  <Grid Name=\"bodies\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (size_t i = 0; i < r.time.size(); i += static_cast<size_t>(stride)) text.body_grid(x, i);
  x << "  </Grid>\n";
  for (size_t b = 0; b < 2; ++b) {
    if (r.axes_dims[b].empty()) continue;
    x << "  <Grid Name=\"" << kBodyGroup[b] << "_axes\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
    for (size_t i = 0; i < r.time.size(); i += static_cast<size_t>(stride)) text.axes_grid(x, b, i);
    x << "  </Grid>\n";
  }
  x << " </Domain>\n</Xdmf>\n";
  x.flush();
  sink.commit(cancel);
}

}  // namespace tethersim
