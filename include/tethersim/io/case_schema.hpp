#pragma once
/// @file case_schema.hpp
/// Every case key in one place: its type, unit, range, default and where it
/// lands in the Model. The case reader, the `--set` parser and the README's
/// key reference all come from this table.
#include <functional>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "tethersim/model.hpp"

namespace tethersim {

/// Inertia: 3 numbers (a diagonal tensor) or 6 (the diagonal, then the
/// off-diagonal entries), held as 6.
enum class KeyKind { Real, Integer, Bool, Vector3, Vector4, Choice, Inertia };

using Vec4 = Eigen::Vector4d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using KeyValue = std::variant<double, long long, bool, Vec3, Vec4, std::string, Vec6>;

/// One case key, e.g. "tether.segments".
struct KeySpec {
  std::string path;           ///< "section.key"
  KeyKind kind;
  std::string unit;           ///< SI unit, "-" when dimensionless
  double lo = 0.0;            ///< lower bound (Real, Integer; each component of a vector)
  double hi = 0.0;            ///< upper bound
  long long ilo = 0, ihi = 0; ///< exact bounds of an Integer key (a double cannot hold every int64)
  std::vector<std::string> choices;  ///< the names a Choice key takes
  /// The control law whose key this is (its `controller.type`); empty: every
  /// case's. A case refuses a key of another law than its own.
  std::string law;
  bool lo_open = false;       ///< lo excluded
  bool hi_open = false;       ///< hi excluded
  std::optional<KeyValue> default_value;  ///< std::nullopt: required
  bool optional_unset = false;            ///< may be absent with no default (e.g. no voltage limit)
  std::string doc;
  std::function<void(Case&, const KeyValue&)> assign;

  bool required() const { return !default_value && !optional_unset; }
  /// "a number in (0, 1e6]" and the like, for error messages.
  std::string expectation() const;
  /// Empty when v is in range, otherwise what is wrong.
  std::string range_error(const KeyValue& v) const;
};

/// The full table, in README order.
const std::vector<KeySpec>& case_schema();

/// Key lookup; nullptr when unknown.
const KeySpec* find_key(const std::string& path);

/// The section names that may appear in a case file.
std::vector<std::string> case_sections();

/// Markdown table of every key (for the README).
std::string schema_markdown();

/// Largest accepted tether.segments: refuses absurd sizes up front.
inline constexpr long long kMaxSegments = 20000;
/// Largest simulation.hold_beads: the held voltage's response is a dense
/// block of 3 + 6 beads states, evaluated at every residual (n^2 work).
inline constexpr long long kMaxHoldBeads = 32;

}  // namespace tethersim
