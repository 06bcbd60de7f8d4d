/// @file campaign_keys.cpp
/// Every key a campaign file takes, with its meaning and range: what the
/// parser accepts (campaign_table_keys) and what `tethersim keys --campaign`
/// prints come from this one table.
#include <set>
#include <string>
#include <vector>

#include "tethersim/campaign/campaign.hpp"

namespace tethersim {

const std::vector<CampaignKey>& campaign_keys() {
  static const std::vector<CampaignKey> keys = {
      {"campaign", "case", "string", "the base case file, relative to the campaign file (required)"},
      {"campaign", "samples", "integer in [1, 1e7]; default 1",
       "Monte Carlo repeats per grid point; a Sobol design's rows; a subset simulation's runs a level"},
      {"campaign", "seed", "integer >= 0; default 1", "Philox seed of every draw and of the sensor noise"},
      {"campaign", "models", "array of \"single_spring\", \"lumped\"; default both", "the tether models every draw runs"},
      {"campaign", "lumped_segments", "integer in [2, 20000]; default 50", "segments of the lumped model"},
      {"campaign", "method", "\"monte_carlo\" (default), \"sobol\", \"subset\"",
       "how the draws are made: plain draws, a Saltelli design (Sobol indices), subset simulation of the loss"},
      {"campaign", "level_probability", "1/k for a whole k >= 2; default 0.1", "subset: the fraction of a level seeding the next"},
      {"campaign", "max_levels", "integer in [1, 30]; default 8", "subset: levels at most, the first included"},
      {"campaign", "noise_hold", "number in [0, 1); default 0.8",
       "subset: the probability a chain's candidate keeps its state's sensor noise (else a fresh draw)"},
      {"campaign", "loss", "array of conditions; default [\"rupture\", \"collision\", \"attachment_lost\", "
                           "\"slack_after_capture\"]",
       "what loses the capture: rupture, collision, attachment_lost, slack_after_capture, tether_end, not_settled, "
       "{ slack_longer_than = S }, { min_tension_below = N, after = S | before = S }"},
      {"campaign", "settle_fraction", "number in (0, 1]; default 0.01", "|dv(t_end)| above this x |dv(0)| is not_settled"},
      {"campaign", "keep", "array of rules; default none",
       "time series kept under /runs: \"first:K\", \"lost\", \"outcome:NAME\", \"worst:METRIC:K\", \"least:METRIC:K\""},
      {"campaign", "keep_runs", "integer in [0, 1000]; default 0", "keep = [\"first:K\"] (give one of keep and keep_runs)"},
      {"campaign", "keep_limit_mb", "number in (0, 1e7]; default 1024", "bound of the kept runs on the file [MiB]"},
      {"campaign", "set", "array of \"KEY=VALUE\"", "overrides of the base case for every arm (KEY[i] for a component)"},
      {"dispersion", "key", "a case key, or KEY[i] for a vector component (required)", "the dispersed input"},
      {"dispersion", "distribution", "\"normal\", \"truncated_normal\", \"uniform\", \"lognormal\", \"choice\"",
       "its distribution (required)"},
      {"dispersion", "mean", "finite number", "normal, truncated_normal: the mean [key's unit]"},
      {"dispersion", "std", "number > 0", "normal, truncated_normal: the standard deviation [key's unit]"},
      {"dispersion", "min", "finite number", "uniform, truncated_normal: the lower bound [key's unit]"},
      {"dispersion", "max", "finite number > min", "uniform, truncated_normal: the upper bound [key's unit]"},
      {"dispersion", "mu", "finite number", "lognormal: the mean of ln X"},
      {"dispersion", "sigma", "number > 0", "lognormal: the standard deviation of ln X"},
      {"dispersion", "values", "array of numbers", "choice: the values, drawn with equal probability"},
      {"grid", "key", "a case key, or KEY[i] (required)", "the gridded input"},
      {"grid", "values", "array of numbers", "the axis's values (one of values, linspace, logspace)"},
      {"grid", "linspace", "[a, b, n]", "n values from a to b, evenly spaced"},
      {"grid", "logspace", "[a, b, n], a, b > 0", "n values from a to b, evenly spaced in log"},
      {"grid", "link", "array of case keys", "keys set to the axis's value too (e.g. a position with a length)"},
      {"variant", "name", "[A-Za-z0-9_-], at most 32 characters (required)", "the variant's name: arms VARIANT.MODEL"},
      {"variant", "set", "array of \"KEY=VALUE\"", "overrides of this variant, after [campaign] set"},
  };
  return keys;
}

std::set<std::string> campaign_table_keys(const std::string& table) {
  std::set<std::string> out;
  for (const CampaignKey& k : campaign_keys())
    if (k.table == table) out.insert(k.key);
  return out;
}

std::string campaign_keys_markdown() {
  std::string s = "| table | key | range | meaning |\n|---|---|---|---|\n";
  auto cell = [](std::string x) {
    for (size_t p = 0; (p = x.find('|', p)) != std::string::npos; p += 2) x.replace(p, 1, "\\|");
    return x;
  };
  for (const CampaignKey& k : campaign_keys())
    s += "| `" + std::string(k.table == "campaign" ? "[campaign]" : "[[" + k.table + "]]") + "` | `" + k.key + "` | " +
         cell(k.range) + " | " + cell(k.meaning) + " |\n";
  return s;
}

}  // namespace tethersim
