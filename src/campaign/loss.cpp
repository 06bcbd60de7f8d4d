/// @file loss.cpp
/// The loss criterion of a campaign ([campaign] loss): what it counts lost,
/// what outcomes it gives, how it reads and how it says itself.
#include "campaign/loss.hpp"

#include <algorithm>
#include <cmath>

#include "tethersim/text.hpp"

namespace tethersim {
namespace {

using strict_toml::fail;

/// Outcomes a run can have whether or not the criterion names them: the
/// physical ends of a run, named when they happen (not losses unless listed).
constexpr Outcome kAlwaysNamed[] = {Outcome::Rupture, Outcome::Collision, Outcome::AttachmentLost};

/// The conditions a string names (those with no parameter).
constexpr Outcome kPlainConditions[] = {Outcome::Rupture,           Outcome::Collision, Outcome::AttachmentLost,
                                        Outcome::SlackAfterCapture, Outcome::TetherEnd, Outcome::NotSettled};

std::string plain_names() {
  std::string s;
  for (Outcome o : kPlainConditions) s += std::string(s.empty() ? "" : ", ") + "\"" + outcome_name(o) + "\"";
  return s;
}

/// One inline table: { slack_longer_than = S } or { min_tension_below = N, after = S | before = S }.
LossCriterion::Condition table_condition(const toml::table& t, const std::string& origin, const std::string& where) {
  LossCriterion::Condition c;
  if (t.contains("slack_longer_than")) {
    strict_toml::only_keys(t, origin, where, {"slack_longer_than"});
    c.outcome = Outcome::LongSlack;
    c.value = strict_toml::number(t, origin, where, "slack_longer_than");
    if (c.value < 0.0) fail(origin, where + ".slack_longer_than", "expected a duration >= 0 s");
    return c;
  }
  if (t.contains("min_tension_below")) {
    strict_toml::only_keys(t, origin, where, {"min_tension_below", "after", "before"});
    c.outcome = Outcome::LowTension;
    c.value = strict_toml::number(t, origin, where, "min_tension_below");
    if (c.value <= 0.0) fail(origin, where + ".min_tension_below", "expected a tension > 0 N");
    if (t.contains("after")) {
      c.after = strict_toml::number(t, origin, where, "after");
      if (c.after < 0.0) fail(origin, where + ".after", "expected a time >= 0 s");
    }
    if (t.contains("before")) {
      if (t.contains("after")) fail(origin, where, "give 'after' (from a time on) or 'before' (up to a time), not both");
      c.before = strict_toml::number(t, origin, where, "before");
      if (!(c.before > 0.0)) fail(origin, where + ".before", "expected a time > 0 s");
    }
    return c;
  }
  fail(origin, where, "expected { slack_longer_than = S } or { min_tension_below = N, after = S } (or before = S)");
}

LossCriterion::Condition condition(const toml::node& n, const std::string& origin, const std::string& where) {
  if (const auto* t = n.as_table()) return table_condition(*t, origin, where);
  const auto* s = n.as_string();
  if (!s) fail(origin, where, "expected a condition's name or an inline table, got " + strict_toml::type_name(n));
  for (Outcome o : kPlainConditions)
    if (s->get() == outcome_name(o)) return {o};
  if (s->get() == outcome_name(Outcome::LongSlack) || s->get() == outcome_name(Outcome::LowTension))
    fail(origin, where, "'" + s->get() + "' takes a value: write it as an inline table, { " + s->get() + " = ... }");
  fail(origin, where, "unknown condition '" + printable(s->get()) + "'; expected one of " + plain_names() +
                          ", { slack_longer_than = S }, { min_tension_below = N, after = S }");
}

std::string seconds(double x) { return number_text(x) + " s"; }

}  // namespace

LossCriterion default_loss_criterion() {
  LossCriterion c;
  for (Outcome o : {Outcome::Rupture, Outcome::Collision, Outcome::AttachmentLost, Outcome::SlackAfterCapture})
    c.conditions.push_back({o});
  return c;
}

bool LossCriterion::lost(Outcome o) const {
  return std::any_of(conditions.begin(), conditions.end(), [o](const Condition& c) { return c.outcome == o; });
}

std::vector<Outcome> LossCriterion::outcomes() const {
  std::vector<Outcome> out;
  for (int k = 0; k < kOutcomes; ++k) {
    const Outcome o = static_cast<Outcome>(k);
    const bool always = o == Outcome::Captured || o == Outcome::NotSettled || o == Outcome::Failed ||
                        o == Outcome::InvalidDraw ||
                        std::find(std::begin(kAlwaysNamed), std::end(kAlwaysNamed), o) != std::end(kAlwaysNamed);
    if (always || lost(o)) out.push_back(o);
  }
  return out;
}

std::string LossCriterion::text() const {
  std::string s = "[";
  for (const Condition& c : conditions) {
    s += s.size() > 1 ? ", " : "";
    if (c.outcome == Outcome::LongSlack) {
      s += "{ slack_longer_than = " + number_text(c.value) + " }";
    } else if (c.outcome == Outcome::LowTension) {
      s += "{ min_tension_below = " + number_text(c.value) +
           (std::isnan(c.after) ? std::string() : ", after = " + number_text(c.after)) +
           (std::isnan(c.before) ? std::string() : ", before = " + number_text(c.before)) + " }";
    } else {
      s += std::string("\"") + outcome_name(c.outcome) + "\"";
    }
  }
  return s + "]";
}

std::string LossCriterion::definition() const {
  std::string s;
  for (const Condition& c : conditions) {
    s += s.empty() ? "" : ", ";
    switch (c.outcome) {
      case Outcome::SlackAfterCapture: s += "slack_after_capture (any slack, or all tether paid out)"; break;
      case Outcome::TetherEnd: s += "tether_end (all tether paid out)"; break;
      case Outcome::NotSettled: s += "not_settled (|delta v| at the end above settle_fraction of |delta v(0)|)"; break;
      case Outcome::LongSlack: s += "slack_longer_than (a slack stretch longer than " + seconds(c.value) + ")"; break;
      case Outcome::LowTension:
        s += "min_tension_below (the target end's tension below " + number_text(c.value) + " N " +
             (!std::isnan(c.before) ? "up to " + seconds(c.before)
              : std::isnan(c.after) ? std::string("after the capture window")
                                    : "from " + seconds(c.after) + " on") +
             ")";
        break;
      default: s += outcome_name(c.outcome);
    }
  }
  return "capture lost: " + s +
         "; the first that holds names the outcome; among the runs that reached their end (status 0), failed runs "
         "and invalid draws left out of the denominator";
}

LossCriterion parse_loss_criterion(const toml::node& n, const std::string& origin) {
  const auto* a = n.as_array();
  if (!a) fail(origin, "campaign.loss", "expected an array of conditions, got " + strict_toml::type_name(n));
  if (a->empty()) fail(origin, "campaign.loss", "expected at least one condition (leave the key out for the default)");
  LossCriterion c;
  for (size_t k = 0; k < a->size(); ++k) {
    const std::string where = "campaign.loss[" + std::to_string(k) + "]";
    const LossCriterion::Condition x = condition(*a->get(k), origin, where);
    if (c.lost(x.outcome)) fail(origin, where, std::string("'") + outcome_name(x.outcome) + "' listed twice");
    c.conditions.push_back(x);
  }
  return c;
}

}  // namespace tethersim
