// Campaigns: draws that depend only on (seed, sample, key), bit-identical
// files for 1 and 2 threads and after a kill -9 and --resume, failures
// recorded while the campaign goes on, bad campaign files refused, and the
// statistics against closed forms.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <random>
#include <sstream>

#include "io/hdf5_io.hpp"
#include "support/cli.hpp"
#include "support/test_cases.hpp"
#include "tethersim/campaign/campaign.hpp"
#include "tethersim/campaign/checkpoint.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/text.hpp"
#include "tethersim/analysis/statistics.hpp"
#include "tethersim/analysis/sobol.hpp"

namespace fs = std::filesystem;

namespace tethersim {
namespace {

fs::path work_dir() { return testing::scratch_dir("campaign"); }

/// Writes a campaign file on the shipped closed-loop case.
std::string campaign_file(const std::string& name, const std::string& body) {
  const fs::path p = work_dir() / name;
  std::ofstream(p) << "[campaign]\ncase = \"" << testing::source_path("cases/paper_closed_loop.toml") << "\"\n"
                   << body;
  return p.string();
}

/// Each campaign body of `bad` is refused with an InputError whose message
/// holds its paired text (the key or entry it names).
void expect_refused(const std::vector<std::pair<std::string, std::string>>& bad) {
  for (const auto& [body, what] : bad) {
    try {
      read_campaign(campaign_file("bad.toml", body));
      ADD_FAILURE() << "accepted:\n" << body;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  }
}

/// Every dataset and attribute of an HDF5 file, as raw bytes by path, except
/// the ones that hold wall-clock times.
using Dump = std::map<std::string, std::string>;

herr_t dump_attr(hid_t loc, const char* name, const H5A_info_t*, void* data) {
  auto* d = static_cast<std::pair<Dump*, std::string>*>(data);
  if (std::strstr(name, "wall_time")) return 0;
  const hid_t a = H5Aopen(loc, name, H5P_DEFAULT);
  const hid_t t = H5Aget_type(a), s = H5Aget_space(a);
  std::string bytes(H5Tget_size(t) * static_cast<size_t>(H5Sget_simple_extent_npoints(s)), '\0');
  H5Aread(a, t, bytes.data());
  (*d->first)[d->second + "@" + name] = bytes;
  H5Sclose(s);
  H5Tclose(t);
  H5Aclose(a);
  return 0;
}

herr_t dump_object(hid_t root, const char* name, const H5O_info_t* info, void* data) {
  auto* d = static_cast<Dump*>(data);
  const hid_t o = H5Oopen(root, name, H5P_DEFAULT);
  std::pair<Dump*, std::string> ctx{d, name};
  H5Aiterate2(o, H5_INDEX_NAME, H5_ITER_INC, nullptr, dump_attr, &ctx);
  if (info->type == H5O_TYPE_DATASET && !std::strstr(name, "wall_time")) {
    const hid_t t = H5Dget_type(o), s = H5Dget_space(o);
    std::string bytes(H5Tget_size(t) * static_cast<size_t>(H5Sget_simple_extent_npoints(s)), '\0');
    if (!bytes.empty()) H5Dread(o, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, bytes.data());
    (*d)[name] = bytes;
    H5Sclose(s);
    H5Tclose(t);
  }
  H5Oclose(o);
  return 0;
}

Dump dump(const std::string& path) {
  Dump d;
  h5::Handle f = h5::open_read(path);
  H5Ovisit2(f.get(), H5_INDEX_NAME, H5_ITER_INC, dump_object, &d, H5O_INFO_BASIC);
  return d;
}

SweepOptions options(const std::string& out, int threads) {
  SweepOptions o;
  o.output = out;
  o.threads = threads;
  return o;
}

const std::string kDispersed = R"(samples = 8
seed = 20261215
models = ["single_spring", "lumped"]
lumped_segments = 4
keep_runs = 2
set = ["simulation.t_end=4"]
[[dispersion]]
key = "target.mass"
distribution = "lognormal"
mu = 4.6
sigma = 0.1
[[dispersion]]
key = "target.velocity[0]"
distribution = "uniform"
min = -2.5
max = -1.5
[[dispersion]]
key = "target.velocity[2]"
distribution = "truncated_normal"
mean = 0.0
std = 0.2
min = -0.1
max = 0.1
[[dispersion]]
key = "controller.outer_gain"
distribution = "choice"
values = [10.0, 20.0, 40.0]
)";

TEST(Campaign, OneAndTwoThreadsGiveBitIdenticalFiles) {
  const Campaign c = read_campaign(campaign_file("threads.toml", kDispersed));
  const std::string a = (work_dir() / "t1.h5").string(), b = (work_dir() / "t2.h5").string();
  run_sweep(c, options(a, 1));
  run_sweep(c, options(b, 2));
  const Dump da = dump(a), db = dump(b);
  ASSERT_GT(da.size(), 100u);
  EXPECT_EQ(da, db);
  EXPECT_TRUE(da.count("runs/1/lumped/tether/tension_drum"));  // keep_runs = 2
  EXPECT_FALSE(fs::exists(a + ".partial"));
}

TEST(Campaign, DrawsDependOnlyOnSeedSampleAndKey) {
  const Campaign c = read_campaign(campaign_file("draws.toml", kDispersed));
  // Adding a dispersion of another key leaves the first draws as they were.
  const Campaign more = read_campaign(campaign_file("draws_more.toml", kDispersed + R"(
[[dispersion]]
key = "platform.mass"
distribution = "normal"
mean = 2000.0
std = 100.0
)"));
  for (long long i = 0; i < 8; ++i) {
    const Draw a = draw_sample(c, i), b = draw_sample(more, i);
    for (size_t k = 0; k < a.inputs.size(); ++k) EXPECT_EQ(a.inputs[k], b.inputs[k]) << i << " " << k;
  }
  EXPECT_NE(draw_sample(c, 0).inputs[0], draw_sample(c, 1).inputs[0]);
}

TEST(Campaign, TruncatedNormalIsResampledInsideItsBoundsNeverClamped) {
  const Campaign c = read_campaign(campaign_file("trunc.toml", R"(samples = 20000
[[dispersion]]
key = "target.mass"
distribution = "truncated_normal"
mean = 100.0
std = 10.0
min = 95.0
max = 120.0
)"));
  double sum = 0.0;
  long long at_bound = 0;
  for (long long i = 0; i < c.samples; ++i) {
    const double x = draw_sample(c, i).inputs[0];
    ASSERT_GE(x, 95.0);
    ASSERT_LE(x, 120.0);
    at_bound += x == 95.0 || x == 120.0;
    sum += x;
  }
  EXPECT_EQ(at_bound, 0);  // clamping would pile draws on the bounds
  // Mean of N(100, 10) truncated to [a, b]: mu + s (phi(alpha) - phi(beta)) / (Phi(beta) - Phi(alpha)).
  const double alpha = -0.5, beta = 2.0;
  auto phi = [](double z) { return std::exp(-0.5 * z * z) / std::sqrt(2.0 * M_PI); };
  auto Phi = [](double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); };
  const double mean = 100.0 + 10.0 * (phi(alpha) - phi(beta)) / (Phi(beta) - Phi(alpha));
  // Standard error of the mean: sigma_trunc / sqrt(n) < 10 / sqrt(20000) = 0.071; 5 standard errors.
  EXPECT_NEAR(sum / static_cast<double>(c.samples), mean, 5.0 * 10.0 / std::sqrt(20000.0));
}

TEST(Campaign, InvalidDrawsAndSolverFailuresAreRecordedAndTheCampaignFinishes) {
  // Normal masses around 5 kg with std 10 kg: about 31 % are negative (an
  // invalid draw); a step budget of 100 for some samples: a solver failure.
  const Campaign c = read_campaign(campaign_file("failures.toml", R"(samples = 16
seed = 3
models = ["single_spring"]
set = ["simulation.t_end=2"]
[[dispersion]]
key = "target.mass"
distribution = "normal"
mean = 5.0
std = 10.0
[[dispersion]]
key = "simulation.max_steps"
distribution = "choice"
values = [100, 5000000]
)"));
  const std::string out = (work_dir() / "failures.h5").string();
  const SweepSummary s = run_sweep(c, options(out, 2));
  EXPECT_EQ(s.done, 16);
  const long long invalid = s.counts[0][static_cast<size_t>(Outcome::InvalidDraw)];
  const long long failed = s.counts[0][static_cast<size_t>(Outcome::Failed)];
  EXPECT_GT(invalid, 0);
  EXPECT_GT(failed, 0);
  h5::Handle f = h5::open_read(out);
  const auto status = h5::read_ints(f.get(), "samples/single_spring/status");
  const auto message = h5::read_strings(f.get(), "samples/single_spring/message");
  const auto mass = h5::read_doubles(f.get(), "samples/inputs/target.mass");
  for (size_t i = 0; i < status.size(); ++i) {
    if (mass[i] <= 0.0) {
      EXPECT_EQ(status[i], static_cast<long long>(RunStatus::InvalidInput)) << i;
      EXPECT_NE(message[i].find("target.mass"), std::string::npos) << message[i];
    }
    if (status[i] == static_cast<long long>(RunStatus::BudgetExceeded))
      EXPECT_NE(message[i].find("max_steps"), std::string::npos) << message[i];
    if (status[i] == 0) EXPECT_TRUE(message[i].empty());
  }
}

TEST(Campaign, ATumblingTargetLostAtItsAttachmentIsALossAndTheCheckpointTakesIt) {
  // capture_tumbling.toml with a hull of 5 to 25 deg: the tether reaches the
  // narrow ones within 20 s (attachment_lost), not the wide ones.
  const fs::path p = work_dir() / "tumbling.toml";
  std::ofstream(p) << "[campaign]\ncase = \"" << testing::source_path("cases/capture_tumbling.toml") << "\"\n"
                   << R"(samples = 6
seed = 5
models = ["single_spring"]
set = ["simulation.t_end=20", "controller.sample_rate_hz=200", "motor.voltage_limit=12"]
[[dispersion]]
key = "target.attachment_angle_limit"
distribution = "uniform"
min = 0.0873
max = 0.436
)";
  const Campaign c = read_campaign(p.string());
  const std::string out = (work_dir() / "tumbling.h5").string();
  const SweepSummary s = run_sweep(c, options(out, 2));
  ASSERT_EQ(s.done, 6);
  const long long lost = s.counts[0][static_cast<size_t>(Outcome::AttachmentLost)];
  EXPECT_GT(lost, 0);
  EXPECT_LT(lost, 6);
  h5::Handle f = h5::open_read(out);
  const auto outcome = h5::read_ints(f.get(), "samples/single_spring/outcome");
  const auto angle = h5::read_doubles(f.get(), "samples/single_spring/max_attachment_angle_rad");
  const auto limit = h5::read_doubles(f.get(), "samples/inputs/target.attachment_angle_limit");
  for (size_t i = 0; i < outcome.size(); ++i) {
    const bool at_limit = outcome[i] == static_cast<long long>(Outcome::AttachmentLost);
    // Lost exactly where the largest angle reached the sample's limit (the root's tolerance, 1e-6 rad).
    EXPECT_EQ(at_limit, angle[i] >= limit[i] - 1e-6) << i << ": " << angle[i] << " against " << limit[i];
  }
}

TEST(Campaign, TypedDrawsGiveTheCaseAndTheMessageOfTheirTextOverrides) {
  // sample_case sets a draw's typed values on the arm's base read once; the
  // text path formats them as --set text and reads the base case's table
  // again. Dispersed: a Real key that goes out of range (normal masses around
  // 5 kg, std 10 kg), a vector component, an Integer key (the noise seed), a
  // choice, and the deployed length up to beyond length_total (a cross-key
  // check); a grid axis and a variant on top. Both paths must give the same
  // case (the same run, metric for metric, bit for bit) or the same message.
  const Campaign c = read_campaign(campaign_file("typed.toml", R"(samples = 12
seed = 11
lumped_segments = 3
set = ["simulation.t_end=0.3", "controller.sample_rate_hz=200", "sensors.tension_noise_std=0.2"]
[[dispersion]]
key = "target.mass"
distribution = "normal"
mean = 5.0
std = 10.0
[[dispersion]]
key = "target.velocity[1]"
distribution = "normal"
mean = 0.0
std = 0.05
[[dispersion]]
key = "sensors.seed"
distribution = "uniform"
min = 1
max = 1000000
[[dispersion]]
key = "sensors.delta_v_latency"
distribution = "choice"
values = [0.0, 0.01]
[[dispersion]]
key = "tether.deployed_length"
distribution = "uniform"
min = 5.0
max = 400.0
[[grid]]
key = "tether.damping"
values = [0.6, 1.2]
[[variant]]
name = "paper"
[[variant]]
name = "soft"
set = ["controller.outer_gain=10"]
)"));
  int valid = 0, invalid = 0;
  for (long long i = 0; i < c.total_samples(); ++i)
    for (const Arm& arm : c.arms) {
      std::string text_error, typed_error;
      Case text, typed;
      try {
        text = sample_case(c, i, arm, true);
      } catch (const InputError& e) {
        text_error = e.what();
      }
      try {
        typed = sample_case(c, i, arm, false);
      } catch (const InputError& e) {
        typed_error = e.what();
      }
      ASSERT_EQ(text_error, typed_error) << "sample " << i << ", " << arm.name;
      if (!text_error.empty()) {
        ++invalid;
        continue;
      }
      ++valid;
      EXPECT_FALSE(text.toml.empty());
      EXPECT_TRUE(typed.toml.empty());  // a case to be written asks for its text
      EXPECT_EQ(typed.model.sensors.seed, text.model.sensors.seed);
      EXPECT_EQ(typed.model.tether.segments, text.model.tether.segments);
      const RunResult a = simulate(text), b = simulate(typed);
      for (const MetricField& f : metric_fields()) {
        const double x = f.get(a), y = f.get(b);
        EXPECT_TRUE(std::memcmp(&x, &y, sizeof x) == 0) << "sample " << i << ", " << arm.name << ": " << f.name;
      }
    }
  EXPECT_GT(valid, 10);   // both outcomes are exercised
  EXPECT_GT(invalid, 10);
}

TEST(Campaign, BadCampaignFilesAreInputErrorsNamingTheKey) {
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"samples = 0\n", "campaign.samples"},
      {"samples = 2\nbogus = 1\n", "campaign.bogus"},
      {"models = [\"spring\"]\n", "campaign.models"},
      {"[[dispersion]]\nkey = \"target.mas\"\ndistribution = \"normal\"\nmean = 1.0\nstd = 1.0\n", "target.mas"},
      {"[[dispersion]]\nkey = \"target.mass\"\ndistribution = \"gauss\"\n", "distribution"},
      {"[[dispersion]]\nkey = \"target.mass\"\ndistribution = \"normal\"\nmean = 1.0\nstd = -1.0\n", "std"},
      {"[[dispersion]]\nkey = \"target.mass\"\ndistribution = \"uniform\"\nmin = 2.0\nmax = 1.0\n", "max"},
      {"[[dispersion]]\nkey = \"target.velocity\"\ndistribution = \"normal\"\nmean = 1.0\nstd = 1.0\n", "vector"},
      {"[[dispersion]]\nkey = \"target.velocity[3]\"\ndistribution = \"normal\"\nmean = 1.0\nstd = 1.0\n", "component"},
      {"[[dispersion]]\nkey = \"drum.brake\"\ndistribution = \"choice\"\nvalues = [0, 1]\n", "boolean"},
      {"[[grid]]\nkey = \"target.mass\"\nlogspace = [0.0, 10.0, 3]\n", "logspace"},
      {"[[grid]]\nkey = \"target.mass\"\nvalues = [1.0]\nlinspace = [1.0, 2.0, 2]\n", "exactly one"},
      {"[[grid]]\nkey = \"target.mass\"\nvalues = [1.0]\n[[dispersion]]\nkey = \"target.mass\"\ndistribution = "
       "\"uniform\"\nmin = 1.0\nmax = 2.0\n",
       "twice"},
      {"set = [\"tether.segmnts=3\"]\n", "campaign.set"},
  };
  expect_refused(bad);
}

TEST(CampaignLoss, CriteriaReadBackAsTheirTextAndBadOnesNameTheEntry) {
  const Campaign d = read_campaign(campaign_file("loss_default.toml", "samples = 1\n"));
  EXPECT_EQ(d.loss.text(), R"(["rupture", "collision", "attachment_lost", "slack_after_capture"])");
  const Campaign c = read_campaign(campaign_file("loss.toml", R"(loss = ["collision", "tether_end",
  { slack_longer_than = 0.5 }, { min_tension_below = 0.1, after = 5.0 }, "not_settled"]
)"));
  EXPECT_EQ(c.loss.text(), R"(["collision", "tether_end", { slack_longer_than = 0.5 }, )"
                           R"({ min_tension_below = 0.1, after = 5 }, "not_settled"])");
  EXPECT_NE(c.loss.definition().find("longer than 0.5 s"), std::string::npos) << c.loss.definition();
  EXPECT_TRUE(c.loss.lost(Outcome::NotSettled));
  EXPECT_FALSE(c.loss.lost(Outcome::Rupture));
  const Campaign b = read_campaign(campaign_file("before.toml", "loss = [{ min_tension_below = 0.1, before = 20.0 }]\n"));
  EXPECT_EQ(b.loss.text(), "[{ min_tension_below = 0.1, before = 20 }]");
  EXPECT_NE(b.loss.definition().find("up to 20 s"), std::string::npos) << b.loss.definition();
  // Rupture is not a loss here but still an outcome a run can have.
  const std::vector<Outcome> o = c.loss.outcomes();
  EXPECT_NE(std::find(o.begin(), o.end(), Outcome::Rupture), o.end());
  EXPECT_EQ(std::find(o.begin(), o.end(), Outcome::SlackAfterCapture), o.end());
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"loss = \"collision\"\n", "expected an array"},
      {"loss = []\n", "at least one"},
      {"loss = [\"colision\"]\n", "key 'campaign.loss[0]': unknown condition 'colision'"},
      {"loss = [\"rupture\", \"rupture\"]\n", "key 'campaign.loss[1]': 'rupture' listed twice"},
      {"loss = [\"slack_longer_than\"]\n", "takes a value"},
      {"loss = [{ slack_longer_than = -1.0 }]\n", "campaign.loss[0].slack_longer_than"},
      {"loss = [{ min_tension_below = 0.0 }]\n", "campaign.loss[0].min_tension_below"},
      {"loss = [{ min_tension_below = 0.1, after = -2.0 }]\n", "campaign.loss[0].after"},
      {"loss = [{ min_tension_below = 0.1, after = 1.0, before = 2.0 }]\n", "not both"},
      {"loss = [{ min_tension_below = 0.1, before = 0.0 }]\n", "campaign.loss[0].before"},
      {"loss = [{ min_tension_below = 0.1, upto = 2.0 }]\n", "upto"},
      {"loss = [{ slack_shorter_than = 1.0 }]\n", "campaign.loss[0]"},
      {"loss = [3]\n", "campaign.loss[0]"},
  };
  expect_refused(bad);
}

TEST(CampaignLoss, TheFirstConditionThatHoldsNamesTheOutcome) {
  // A run that collided after a 0.3 s slack that paid the tether out.
  RunResult r;
  r.metrics.first_slack_s = 1.0;
  r.metrics.longest_slack_s = 0.3;
  r.metrics.collision = true;
  r.metrics.initial_delta_v_mps = -1.0;
  r.metrics.final_delta_v_mps = -0.5;
  r.metrics.capture_window_s = 4.0;
  r.events.push_back({2.0, EventKind::TetherEnd, ""});
  for (auto [t, T] : {std::pair{0.0, 3.0}, {3.0, 0.05}, {6.0, 2.0}, {8.0, 0.5}}) r.tension_floor.observe(t, T);
  auto with = [](std::vector<LossCriterion::Condition> c) {
    LossCriterion l;
    l.conditions = std::move(c);
    return l;
  };
  using C = LossCriterion::Condition;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(classify(r, default_loss_criterion(), 0.01), Outcome::Collision);
  EXPECT_EQ(classify(r, with({C{Outcome::TetherEnd}, C{Outcome::Collision}}), 0.01), Outcome::TetherEnd);
  // Not listed, the collision is still named (the run ended there), not a loss.
  EXPECT_EQ(classify(r, with({C{Outcome::LongSlack, 0.5}}), 0.01), Outcome::Collision);
  EXPECT_EQ(classify(r, with({C{Outcome::LongSlack, 0.2}}), 0.01), Outcome::LongSlack);
  // After the window (4 s) the least tension is 0.5 N; from 2 s on it is 0.05 N.
  EXPECT_EQ(classify(r, with({C{Outcome::LowTension, 0.4, nan}}), 0.01), Outcome::Collision);
  EXPECT_EQ(classify(r, with({C{Outcome::LowTension, 0.6, nan}}), 0.01), Outcome::LowTension);
  EXPECT_EQ(classify(r, with({C{Outcome::LowTension, 0.1, 2.0}}), 0.01), Outcome::LowTension);
  // Up to 2 s the least tension is 3 N; up to 3 s, 0.05 N.
  EXPECT_EQ(classify(r, with({C{Outcome::LowTension, 1.0, nan, 2.0}}), 0.01), Outcome::Collision);
  EXPECT_EQ(classify(r, with({C{Outcome::LowTension, 1.0, nan, 3.0}}), 0.01), Outcome::LowTension);
  // The performance is the criterion's margin: (least tension / N - 1), at
  // most 0 once lost; the collision's margin 0 when only it is listed.
  Case k = parse_case(read_input_file(testing::source_path("cases/paper_closed_loop.toml"), "case"), "case");
  EXPECT_DOUBLE_EQ(performance(r, k, with({C{Outcome::LowTension, 1.0, nan, 2.0}}), 0.01), 2.0);
  EXPECT_LE(performance(r, k, with({C{Outcome::LowTension, 1.0, nan, 3.0}}), 0.01), 0.0);
  EXPECT_DOUBLE_EQ(performance(r, k, with({C{Outcome::LowTension, 0.1, nan, 3.0}}), 0.01), -0.5);
  EXPECT_LE(performance(r, k, with({C{Outcome::Collision}}), 0.01), 0.0);
  r.metrics.collision = false;
  EXPECT_EQ(classify(r, with({C{Outcome::LongSlack, 0.5}}), 0.01), Outcome::NotSettled);
  EXPECT_EQ(classify(r, with({C{Outcome::LongSlack, 0.5}}), 0.6), Outcome::Captured);
  EXPECT_EQ(classify(r, with({C{Outcome::NotSettled}}), 0.01), Outcome::NotSettled);
}

TEST(CampaignLoss, AUsersCriterionCountsTheRunsItsConditionSelects) {
  // The 200 Hz loop with sensor noise snaps slack and taut after 24 s: every
  // run is lost by the default criterion. Counted by its longest slack
  // against the median of the campaign's, about half are.
  const std::string noisy = R"(models = ["single_spring"]
set = ["simulation.t_end=30", "controller.sample_rate_hz=200", "motor.voltage_limit=12",
       "sensors.tension_noise_std=0.5", "sensors.delta_v_noise_std=0.01"]
[[grid]]
key = "sensors.seed"
values = [1, 2, 3, 4, 5, 6]
)";
  const Campaign d = read_campaign(campaign_file("noisy_default.toml", noisy));
  const std::string out_d = (work_dir() / "noisy_default.h5").string();
  const SweepSummary sd = run_sweep(d, options(out_d, 2));
  ASSERT_EQ(sd.counts[0][static_cast<size_t>(Outcome::SlackAfterCapture)], 6);
  h5::Handle fd = h5::open_read(out_d);
  std::vector<double> longest = h5::read_doubles(fd.get(), "samples/single_spring/longest_slack_s");
  std::vector<double> sorted = longest;
  std::sort(sorted.begin(), sorted.end());
  const double median = 0.5 * (sorted[2] + sorted[3]);
  ASSERT_LT(sorted[2], sorted[3]);
  const Campaign c = read_campaign(campaign_file("noisy_user.toml", "loss = [\"collision\", { slack_longer_than = " +
                                                                       number_text(median) + " }]\n" + noisy));
  const std::string out_c = (work_dir() / "noisy_user.h5").string();
  const SweepSummary sc = run_sweep(c, options(out_c, 2));
  h5::Handle fc = h5::open_read(out_c);
  const std::vector<long long> outcome = h5::read_ints(fc.get(), "samples/single_spring/outcome");
  for (size_t i = 0; i < outcome.size(); ++i)
    EXPECT_EQ(outcome[i] == static_cast<long long>(Outcome::LongSlack), longest[i] > median) << i;
  EXPECT_EQ(sc.counts[0][static_cast<size_t>(Outcome::LongSlack)], 3);
  EXPECT_EQ(loss_of(sc.counts[0], c.loss).p, 0.5);
  EXPECT_EQ(h5::read_string_attribute(fc.get(), "statistics/single_spring/loss", "lost_outcomes"),
            "collision,slack_longer_than");
  EXPECT_EQ(h5::read_doubles(fc.get(), "statistics/single_spring/loss")[0], 0.5);
  EXPECT_EQ(h5::read_string_attribute(fd.get(), "statistics/single_spring/loss", "lost_outcomes"),
            "slack_after_capture,collision,rupture,attachment_lost");
}

TEST(CampaignSobol, ADesignThroughTheCampaignApportionsThePeakToTheInputThatDrivesIt) {
  // Undamped braked spring: peak = |v0| sqrt(k mu), linear in v0; the drum's
  // viscous friction cannot act on a braked drum. So S_v0 = ST_v0 = 1 and the
  // friction's total index is 0 to the last bit (its mixed runs repeat the
  // base runs exactly).
  const Campaign c = read_campaign(campaign_file("sobol.toml", R"(samples = 64
method = "sobol"
models = ["single_spring"]
set = ["tether.damping=0", "simulation.t_end=1.5", "controller.enabled=false", "drum.brake=true"]
[[dispersion]]
key = "target.velocity[0]"
distribution = "uniform"
min = -2.5
max = -1.5
[[dispersion]]
key = "drum.viscous_friction"
distribution = "lognormal"
mu = -9.3
sigma = 0.3
)"));
  EXPECT_EQ(c.total_samples(), 64 * 4);
  const std::string out = (work_dir() / "sobol.h5").string();
  run_sweep(c, options(out, 2));
  h5::Handle f = h5::open_read(out);
  const std::vector<double> first = h5::read_doubles(f.get(), "statistics/sobol/single_spring/peak_tension_N/first");
  const std::vector<double> total = h5::read_doubles(f.get(), "statistics/sobol/single_spring/peak_tension_N/total");
  ASSERT_EQ(first.size(), 6u);
  for (const std::vector<double>* x : {&first, &total}) {
    EXPECT_LE((*x)[1], 1.0);  // v0's index: 1 inside its interval
    EXPECT_GE((*x)[2], 1.0);
    EXPECT_NEAR((*x)[0], 1.0, (*x)[2] - (*x)[1]);
  }
  EXPECT_EQ(total[3], 0.0);  // the friction's total index
  // The design's inputs: v0 uniform over its bounds, the friction lognormal's quantiles.
  const std::vector<double> v0 = h5::read_doubles(f.get(), "samples/inputs/target.velocity[0]");
  EXPECT_GE(*std::min_element(v0.begin(), v0.end()), -2.5);
  EXPECT_LE(*std::max_element(v0.begin(), v0.end()), -1.5);
  // Each sample's inputs are the design's point through the inverse CDFs:
  // v0 = min + u (max - min), and Phi((ln b - mu)/sigma) = u for the friction.
  const std::vector<double> b = h5::read_doubles(f.get(), "samples/inputs/drum.viscous_friction");
  for (size_t k = 0; k < v0.size(); ++k) {
    const std::vector<double> u = saltelli_point(static_cast<long long>(k), 2, c.seed);
    EXPECT_NEAR(v0[k], -2.5 + u[0], 1e-15);
    EXPECT_NEAR(0.5 * std::erfc(-(std::log(b[k]) + 9.3) / 0.3 / std::sqrt(2.0)), u[1], 1e-12) << k;
  }
  // A one-input design, a grid and an unknown method are refused.
  expect_refused({
           {"method = \"sobol\"\n[[dispersion]]\nkey = \"target.mass\"\ndistribution = \"uniform\"\nmin = 90.0\nmax = 110.0\n",
            "at least two"},
           {"method = \"sobol\"\n[[grid]]\nkey = \"target.mass\"\nvalues = [90.0, 110.0]\n", "grid"},
           {"method = \"latin\"\n", "campaign.method"}});
}

TEST(Campaign, StatisticsOfAGridMatchTheClosedForms) {
  // Undamped spring, drum braked: peak tension = |v0| sqrt(k mu) exactly, so
  // a linspace of v0 gives a linspace of peaks, whose statistics are closed
  // forms: mean (a + b)/2, sample std h sqrt(n (n + 1) / 12), percentile q at
  // a + q (b - a), Spearman -1 (peak falls as v0 rises toward 0).
  const int n = 21;
  const Campaign c = read_campaign(campaign_file("grid.toml", R"(models = ["single_spring"]
set = ["tether.damping=0", "simulation.rtol=1e-10", "simulation.atol=1e-11", "simulation.t_end=2.0",
       "simulation.output_dt=0.001", "controller.enabled=false", "drum.brake=true"]
[[grid]]
key = "target.velocity[0]"
linspace = [-3.0, -1.0, 21]
)"));
  const std::string out = (work_dir() / "grid.h5").string();
  run_sweep(c, options(out, 2));
  const Case base = parse_case(c.case_text, c.case_path, c.case_set);
  const double m1 = base.model.platform.mass, m2 = base.model.target.mass;
  const double k = base.model.tether.EA() / base.model.tether.deployed_length;
  const double g = std::sqrt(k * m1 * m2 / (m1 + m2));  // peak per m/s
  const double lo = 1.0 * g, hi = 3.0 * g, h = (hi - lo) / (n - 1);
  h5::Handle f = h5::open_read(out);
  auto attr = [&](const char* name) {
    double v = 0.0;
    h5::Handle a(H5Aopen_by_name(f.get(), "statistics/single_spring/peak_tension_N", name, H5P_DEFAULT, H5P_DEFAULT),
                 H5Aclose, name);
    H5Aread(a.get(), H5T_NATIVE_DOUBLE, &v);
    return v;
  };
  // The peaks themselves are the closed form to 1e-5 (the spring-mass test's
  // tolerance: the peak is sampled at the solver's steps and 1 ms outputs).
  constexpr double kPeakRel = 1e-5;
  EXPECT_NEAR(attr("mean"), 0.5 * (lo + hi), kPeakRel * hi);
  EXPECT_NEAR(attr("std"), h * std::sqrt(n * (n + 1) / 12.0), kPeakRel * hi);
  EXPECT_NEAR(attr("min"), lo, kPeakRel * hi);
  EXPECT_NEAR(attr("max"), hi, kPeakRel * hi);
  EXPECT_NEAR(attr("p01"), lo + 0.01 * (hi - lo), kPeakRel * hi);
  EXPECT_NEAR(attr("p50"), lo + 0.50 * (hi - lo), kPeakRel * hi);
  EXPECT_NEAR(attr("p99"), lo + 0.99 * (hi - lo), kPeakRel * hi);
  // Spearman: inputs x metrics; peak_tension_N is metric 0.
  const std::vector<double> rho = h5::read_doubles(f.get(), "statistics/sensitivity/single_spring");
  EXPECT_DOUBLE_EQ(rho[0], -1.0);
  // Every run slackens (open loop): P(slack_after_capture) = 1, Wilson [n/(n + z^2), 1].
  const std::vector<double> outcomes = h5::read_doubles(f.get(), "statistics/single_spring/outcomes");
  const double z2 = 1.959963984540054 * 1.959963984540054;
  const size_t row = static_cast<size_t>(Outcome::SlackAfterCapture) * 3;
  EXPECT_EQ(outcomes[row], 1.0);
  EXPECT_NEAR(outcomes[row + 1], n / (n + z2), 1e-12);
  EXPECT_EQ(outcomes[row + 2], 1.0);
}

TEST(Campaign, VariantsCompareControlLawsOnOneBaseCase) {
  // The paper's case sets the double loop's gains. A variant that switches
  // to the pay-out brake leaves them out (they are not the brake's keys)
  // and runs the brake: its arm is the shipped brake case, bit for bit.
  const Campaign c = read_campaign(campaign_file("laws.toml", R"(models = ["single_spring"]
set = ["simulation.t_end=5"]
[[variant]]
name = "paper"
[[variant]]
name = "brake"
set = ["controller.type=payout_brake", "controller.brake_gain=15.4"]
[[grid]]
key = "target.velocity[0]"
linspace = [-2.0, -1.0, 2]
)"));
  const SweepSummary s = run_sweep(c, options((work_dir() / "laws.h5").string(), 2));
  const auto& f = metric_fields();
  const auto is_drum_peak = [](const MetricField& m) { return std::string(m.name) == "peak_tension_drum_N"; };
  const size_t k = static_cast<size_t>(std::find_if(f.begin(), f.end(), is_drum_peak) - f.begin());
  ASSERT_LT(k, f.size());
  const RunResult brake = simulate(read_case(testing::source_path("cases/paper_payout_brake.toml"),
                                             {"simulation.t_end=5"}));
  const RunResult paper = simulate(read_case(testing::source_path("cases/paper_closed_loop.toml"),
                                             {"simulation.t_end=5"}));
  ASSERT_EQ(s.metrics.size(), c.arms.size());
  for (size_t m = 0; m < c.arms.size(); ++m) {
    const bool is_brake = c.arms[m].name.find("brake") != std::string::npos;
    // v0 = -2 m/s is the grid's harder capture: the arm's largest peak.
    EXPECT_EQ(s.metrics[m][k].max, (is_brake ? brake : paper).metrics.peak_tension_drum_N) << c.arms[m].name;
  }
}

TEST(Statistics, ClosedForms) {
  const Summary s = summarize({1.0, 2.0, 3.0, 4.0, NAN});
  EXPECT_EQ(s.count, 4u);
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_DOUBLE_EQ(s.std, std::sqrt(5.0 / 3.0));
  EXPECT_DOUBLE_EQ(s.p50, 2.5);
  EXPECT_DOUBLE_EQ(s.p01, 1.03);
  // Wilson for 3 of 10 at z = 1.96: centre (0.3 + z^2/20)/(1 + z^2/10).
  const double z = 1.959963984540054, z2 = z * z;
  const Interval w = wilson(3, 10);
  const double centre = (0.3 + z2 / 20.0) / (1.0 + z2 / 10.0);
  const double half = z * std::sqrt(0.3 * 0.7 / 10.0 + z2 / 400.0) / (1.0 + z2 / 10.0);
  EXPECT_NEAR(w.lo, centre - half, 1e-15);
  EXPECT_NEAR(w.hi, centre + half, 1e-15);
  // Spearman with ties: x = [1, 2, 2, 3], y = [1, 3, 2, 4]: ranks [1, 2.5, 2.5, 4] and [1, 3, 2, 4].
  EXPECT_NEAR(spearman({1, 2, 2, 3}, {1, 3, 2, 4}), 4.5 / std::sqrt(4.5 * 5.0), 1e-15);
  EXPECT_TRUE(std::isnan(spearman({1, 1, 1}, {1, 2, 3})));
}

TEST(Statistics, QuantileIntervalsAreTheOrderStatisticsOfTheBinomial) {
  // n = 40, the median: the classical interval is [x_(14), x_(27)], of
  // coverage P(14 <= B <= 26) = 0.9615 for B ~ Binomial(40, 1/2).
  std::vector<double> x(40);
  std::iota(x.begin(), x.end(), 1.0);
  const QuantileInterval m = quantile_interval(x, 0.5);
  ASSERT_TRUE(m.available);
  EXPECT_EQ(m.l, 14u);
  EXPECT_EQ(m.u, 27u);
  EXPECT_EQ(m.lo, 14.0);
  EXPECT_EQ(m.hi, 27.0);
  EXPECT_NEAR(m.coverage, 0.961522691715799, 1e-12);
  // p99 needs 0.99^n <= 0.025: n >= ln 0.025 / ln 0.99 = 367.04, so 368.
  EXPECT_FALSE(quantile_interval(x, 0.99).available);
  EXPECT_EQ(quantile_interval(x, 0.99).min_count, 368u);
  std::vector<double> big(368);
  std::iota(big.begin(), big.end(), 1.0);
  EXPECT_TRUE(quantile_interval(big, 0.99).available);
  big.pop_back();
  EXPECT_FALSE(quantile_interval(big, 0.99).available);
}

TEST(Statistics, QuantileIntervalsCoverTheirQuantileAtLeast95PercentOfTheTime) {
  // Repeated synthetic campaigns: n exponential draws of rate 1, whose
  // q-quantile is -ln(1 - q). The intervals are exact for any continuous
  // law, so the fraction that covers it must be the stated coverage
  // (>= 0.95) within the Monte Carlo error of kTrials draws: 3 sigma =
  // 3 sqrt(0.95 0.05 / kTrials) = 0.0065.
  constexpr int kTrials = 10000;
  constexpr double kMonteCarloTol = 3.0 * 0.0021794;
  std::mt19937_64 rng(20261217);
  std::exponential_distribution<double> e(1.0);
  for (auto [n, q] : {std::pair{40, 0.5}, {400, 0.99}, {400, 0.01}, {1000, 0.5}}) {
    const double truth = -std::log1p(-q);
    int covered = 0, with_interval = 0;
    double coverage = 0.0;
    for (int t = 0; t < kTrials; ++t) {
      std::vector<double> x(static_cast<size_t>(n));
      for (double& v : x) v = e(rng);
      std::sort(x.begin(), x.end());
      const QuantileInterval r = quantile_interval(x, q);
      if (!r.available) continue;
      ++with_interval;
      coverage = r.coverage;
      covered += (r.lo <= truth && truth < r.hi) ? 1 : 0;
    }
    ASSERT_EQ(with_interval, kTrials) << "n = " << n << ", q = " << q;
    const double measured = static_cast<double>(covered) / kTrials;
    std::printf("n = %d, q = %.2f: stated coverage %.4f, measured %.4f\n", n, q, coverage, measured);
    EXPECT_GE(coverage, 0.95);
    EXPECT_NEAR(measured, coverage, kMonteCarloTol);
    EXPECT_GE(measured, 0.95 - kMonteCarloTol);
  }
}

/// Runs the CLI; returns the exit code.
int cli(const std::string& args) { return testing::run_cli(args, work_dir(), "/dev/null").code; }

TEST(Campaign, KillNineThenResumeGivesTheUninterruptedFile) {
  const std::string file = campaign_file("resume.toml", R"(samples = 400
seed = 11
models = ["single_spring", "lumped"]
lumped_segments = 8
keep_runs = 3
set = ["simulation.t_end=6"]
[[dispersion]]
key = "target.mass"
distribution = "uniform"
min = 80.0
max = 120.0
)");
  const std::string full = (work_dir() / "full.h5").string(), cut = (work_dir() / "cut.h5").string();
  ASSERT_EQ(cli("sweep " + file + " -o " + full + " --threads 2 --quiet"), 0);
  fs::remove(cut);
  fs::remove(cut + ".partial");
  // Killed without warning after a second, checkpointing every 0.2 s.
  const std::string cmd = "( " + std::string(TETHERSIM_BINARY) + " sweep " + file + " -o " + cut +
                          " --threads 2 --quiet --checkpoint-interval 0.2 & pid=$!; sleep 1; kill -KILL $pid; wait $pid ) "
                          ">/dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()) == -1, false);
  ASSERT_FALSE(fs::exists(cut)) << "the campaign finished before it was killed: lengthen it";
  ASSERT_TRUE(fs::exists(cut + ".partial"));
  {
    // Readable after kill -9: whole records, at most one torn at the end.
    const std::string bytes = testing::slurp(cut + ".partial");
    const Campaign c = read_campaign(file);
    const CheckpointHeader h = checkpoint_header_of(c, 0, 400);
    long long rows = 0;
    const CheckpointScan scan = scan_checkpoint(
        [&](uint64_t at, void* buf, size_t n) {
          if (at + n > bytes.size()) return false;
          std::memcpy(buf, bytes.data() + at, n);
          return true;
        },
        bytes.size(), cut + ".partial", h, [&](CheckpointRow&&, uint64_t) { ++rows; });
    EXPECT_EQ(scan.rows, rows);
    EXPECT_GT(rows, 0);
    EXPECT_LT(rows, 400);
  }
  ASSERT_EQ(cli("sweep " + file + " -o " + cut + " --threads 1 --quiet --resume"), 0);
  EXPECT_FALSE(fs::exists(cut + ".partial"));
  EXPECT_EQ(dump(full), dump(cut));
  // Nothing left to resume now.
  EXPECT_EQ(cli("sweep " + file + " -o " + cut + " --resume --quiet"), 2);
}

}  // namespace
}  // namespace tethersim

namespace tethersim {
namespace {

TEST(Campaign, ShardsMergeInAnyOrderToTheSingleRunFileAndBadSetsAreRefused) {
  const std::string body = R"(samples = 5
seed = 9
models = ["single_spring", "lumped"]
lumped_segments = 4
keep_runs = 3
set = ["simulation.t_end=3"]
[[dispersion]]
key = "target.mass"
distribution = "uniform"
min = 80.0
max = 120.0
[[grid]]
key = "controller.outer_gain"
values = [10.0, 20.0]
)";
  const std::string file = campaign_file("shards.toml", body);
  const std::string other = campaign_file("shards_other.toml", std::string(body).replace(body.find("seed = 9"), 8, "seed = 8"));
  const fs::path d = work_dir();
  auto path = [&](const char* n) { return (d / n).string(); };
  ASSERT_EQ(cli("sweep " + file + " -o " + path("single.h5") + " --quiet"), 0);
  ASSERT_EQ(cli("sweep " + file + " -o " + path("a.h5") + " --range 0:3 --quiet"), 0);
  ASSERT_EQ(cli("sweep " + file + " -o " + path("b.h5") + " --range 3:7 --quiet --threads 1"), 0);
  ASSERT_EQ(cli("sweep " + file + " -o " + path("c.h5") + " --range 7:10 --quiet"), 0);
  ASSERT_EQ(cli("sweep " + other + " -o " + path("o.h5") + " --range 7:10 --quiet"), 0);
  ASSERT_EQ(cli("merge " + path("c.h5") + " " + path("a.h5") + " " + path("b.h5") + " -o " + path("merged.h5") + " --quiet"), 0);
  EXPECT_EQ(dump(path("single.h5")), dump(path("merged.h5")));
  // Refusals, each exit 2 and no output: another campaign, an overlap, a gap.
  fs::remove(path("bad.h5"));
  EXPECT_EQ(cli("merge " + path("a.h5") + " " + path("b.h5") + " " + path("o.h5") + " -o " + path("bad.h5")), 2);
  EXPECT_EQ(cli("merge " + path("a.h5") + " " + path("b.h5") + " " + path("b.h5") + " " + path("c.h5") + " -o " +
                path("bad.h5")),
            2);
  EXPECT_EQ(cli("merge " + path("a.h5") + " " + path("c.h5") + " -o " + path("bad.h5")), 2);
  EXPECT_FALSE(fs::exists(path("bad.h5")));
  try {
    merge_shards({path("a.h5"), path("c.h5")}, path("bad.h5"));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("samples 3:7 are in no shard"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tethersim

namespace tethersim {
namespace {

const std::string kVariantsBody = R"(samples = 4
seed = 7
models = ["single_spring"]
set = ["simulation.t_end=4", "controller.sample_rate_hz=200"]
[[dispersion]]
key = "target.velocity[0]"
distribution = "uniform"
min = -2.5
max = -1.5
)";

// Variants run on the same draws: the reference variant with no overrides
// gives the numbers of the same campaign without variants, sample by sample.
TEST(CampaignVariants, RunOnTheSameDrawsAndPairTheLossOfTheCapture) {
  const std::string variants = R"([[variant]]
name = "paper"
[[variant]]
name = "soft"
set = ["controller.outer_gain=10"]
)";
  const Campaign plain = read_campaign(campaign_file("plain.toml", kVariantsBody));
  const Campaign v = read_campaign(campaign_file("variants.toml", kVariantsBody + variants));
  ASSERT_EQ(v.arms.size(), 2u);
  EXPECT_EQ(v.arms[0].name, "paper.single_spring");
  EXPECT_EQ(v.arms[1].name, "soft.single_spring");
  EXPECT_NE(plain.hash(), v.hash());
  const std::string a = (work_dir() / "plain.h5").string(), b = (work_dir() / "variants.h5").string();
  run_sweep(plain, options(a, 2));
  const SweepSummary s = run_sweep(v, options(b, 2));
  const Dump da = dump(a), db = dump(b);
  EXPECT_EQ(da.at("samples/inputs/target.velocity[0]"), db.at("samples/inputs/target.velocity[0]"));
  for (const char* m : {"peak_tension_N", "deployed_length_final_m", "outcome"})
    EXPECT_EQ(da.at(std::string("samples/single_spring/") + m), db.at(std::string("samples/paper.single_spring/") + m)) << m;
  // The variant's override took effect: half the outer gain asks for half
  // the tension (eq. 16, K_Tp delta_v0 at the start).
  h5::Handle f = h5::open_read(b);
  const auto pa = h5::read_doubles(f.get(), "samples/paper.single_spring/peak_tension_N");
  const auto pb = h5::read_doubles(f.get(), "samples/soft.single_spring/peak_tension_N");
  for (size_t i = 0; i < pa.size(); ++i) EXPECT_LT(pb[i], 0.75 * pa[i]) << i;
  ASSERT_EQ(s.comparisons.size(), 1u);
  EXPECT_EQ(s.comparisons[0].name, "soft_vs_paper.single_spring");
  EXPECT_EQ(s.comparisons[0].loss.n, 4u);
  EXPECT_EQ(h5::read_string_attribute(f.get(), ".", "arms"), "paper.single_spring,soft.single_spring");
  EXPECT_TRUE(db.count("statistics/variants/soft_vs_paper.single_spring@loss_difference"));
  EXPECT_TRUE(db.count("statistics/paper.single_spring/loss"));
}

TEST(CampaignVariants, BadVariantsAreInputErrorsNamingTheKey) {
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"[[variant]]\nset = []\n", "variant[0].name"},
      {"[[variant]]\nname = \"a b\"\n", "variant[0].name"},
      {"[[variant]]\nname = \"a\"\n[[variant]]\nname = \"a\"\n", "names two variants"},
      {"[[variant]]\nname = \"a\"\nset = [\"target.velocity=[-2, 0, 0]\"]\n", "must not change the draws"},
      {"[[variant]]\nname = \"a\"\nset = [\"target.velocity =[-2.0, 0, 0]\"]\n", "dispersed or gridded"},
      {"[[variant]]\nname = \"a\"\nset = [\"sensors.seed=7\"]\n", "sensors.seed"},
      {"[[variant]]\nname = \"a\"\nset = [\"tether.segments=3\"]\n", "set by the models"},
      {"[[variant]]\nname = \"a\"\nset = [\"controller.kq=3\"]\n", "variant[0].set"},
      {"[[variant]]\nname = \"a\"\nset = [\"controller.reference_filter=0.2\", \"controller.sample_rate_hz=0\"]\n",
       "sampled control"},
      {"[[variant]]\nname = \"a\"\nbogus = 1\n", "variant[0].bogus"},
      {"variant = 3\n", "variant"},
  };
  for (const auto& [body, key] : bad) {
    std::string text = kVariantsBody;
    // A top-level key must come before the first table.
    if (body.rfind("variant =", 0) == 0) text = body + kVariantsBody;
    else text += body;
    try {
      read_campaign(campaign_file("bad_variant.toml", text));
      ADD_FAILURE() << "accepted:\n" << body;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  }
}

TEST(Statistics, PairedProportionsDifferenceIntervalAndExactMcNemar) {
  using V = std::vector<unsigned char>;
  // Identical arms: no difference, p = 1 (with no discordant pair and
  // phi = 1 the method's interval shrinks to the point: a known property).
  const V x = {1, 0, 1, 1, 0, 0, 1, 0};
  const PairedProportions same = paired_proportions(x, x);
  EXPECT_EQ(same.difference, 0.0);
  EXPECT_LE(same.lo, 0.0);
  EXPECT_GE(same.hi, 0.0);
  EXPECT_EQ(same.mcnemar_p, 1.0);
  // 2 lost by a only, 8 by b only, 10 by neither: exact McNemar
  // 2 P(X <= 2 | 10, 1/2) = 2 (1 + 10 + 45) / 1024.
  V a(20, 0), b(20, 0);
  for (int i = 0; i < 2; ++i) a[static_cast<size_t>(i)] = 1;
  for (int i = 2; i < 10; ++i) b[static_cast<size_t>(i)] = 1;
  const PairedProportions r = paired_proportions(a, b);
  EXPECT_EQ(r.only_a, 2u);
  EXPECT_EQ(r.only_b, 8u);
  EXPECT_DOUBLE_EQ(r.difference, 0.3);
  EXPECT_NEAR(r.mcnemar_p, 2.0 * 56.0 / 1024.0, 1e-14);
  EXPECT_LT(r.lo, r.difference);
  EXPECT_GT(r.hi, r.difference);
  // With phi = 0 (one pair in each cell) Newcombe's method 10 is the
  // square-and-add of the two Wilson intervals.
  const V c = {1, 1, 0, 0}, d = {1, 0, 1, 0};
  const PairedProportions q = paired_proportions(c, d);
  const Interval w = wilson(2, 4);
  EXPECT_NEAR(q.lo, -std::sqrt(2.0) * (w.p - w.lo), 1e-15);
  EXPECT_NEAR(q.hi, std::sqrt(2.0) * (w.hi - w.p), 1e-15);
  // Every pair lost by b alone: the interval excludes 0.
  const PairedProportions all = paired_proportions(V(30, 0), V(30, 1));
  EXPECT_DOUBLE_EQ(all.difference, 1.0);
  EXPECT_GT(all.lo, 0.8);
  EXPECT_NEAR(all.mcnemar_p, 2.0 * std::pow(0.5, 30), 1e-20);
}

}  // namespace
}  // namespace tethersim
