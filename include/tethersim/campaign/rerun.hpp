#pragma once
/// @file rerun.hpp
/// Any sample of a campaign file, run again (`tethersim rerun`): the
/// campaign and base case the file holds, the sample's draw, one arm. A run
/// is a pure function of its case, so the run again must give the file's
/// row bit for bit: its status, outcome, message, every metric and the
/// performance. Whether it did is checked and said.
#include <atomic>
#include <string>
#include <vector>

#include "tethersim/campaign/campaign.hpp"

namespace tethersim {

/// The campaign a campaign file was written by, rebuilt from its root
/// attributes (the campaign's and the base case's text, the samples).
/// InputError when the file is no complete campaign file.
Campaign campaign_of_file(const std::string& path);

struct Rerun {
  Campaign campaign;
  size_t arm = 0;
  long long sample = 0;
  Draw draw;
  SampleResult recorded;           ///< the file's row
  SampleResult again;              ///< the run now
  std::vector<std::string> differences;  ///< what differs ("metric peak_tension_N: 17.2 against 17.3"); empty: identical
  bool same_version = true;        ///< the file's campaign_hash is this build's (the same campaign and version)
  Case kase;                       ///< the sample's case, with its TOML text
  RunResult series;                ///< the run's series (a run that reached its end)
};

/// Runs sample `sample` of arm `arm` (a name; empty: the first) of the
/// campaign file at `path` again. A subset file's sample is a run id of
/// /rare/<arm>. InputError for a sample or arm the file does not hold.
Rerun rerun_sample(const std::string& path, long long sample, const std::string& arm,
                   const std::atomic<bool>* cancel = nullptr);

}  // namespace tethersim
