#pragma once
/// @file campaign.hpp
/// Monte Carlo and grid campaigns (`tethersim sweep`): a campaign file names a
/// base case, dispersions and grid keys; every sample runs each listed model
/// (the single spring, N = 1, and the lumped tether) on the same draw.
///
/// Sample i's draws depend only on (seed, i, key) through Philox 4x32, so one
/// thread, two threads or a resumed campaign give bit-identical datasets.
/// Every run is a pure function of its case: threads share nothing but the
/// read-only campaign.
#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "tethersim/analysis/statistics.hpp"
#include "tethersim/analysis/subset.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {

enum class Distribution { Normal, TruncatedNormal, Uniform, Lognormal, Choice };

struct Dispersion {
  std::string key;        ///< a case key, or "key[i]" for one component of a vector key
  std::string case_key;   ///< the case key itself
  int component = -1;     ///< 0..2 for a vector component, -1 otherwise
  bool integer = false;   ///< the case key takes integers (values are rounded draws of choice only)
  Distribution distribution = Distribution::Normal;
  double mean = 0.0, std = 0.0;      ///< normal, truncated_normal
  double min = 0.0, max = 0.0;       ///< uniform, truncated_normal
  double mu = 0.0, sigma = 0.0;      ///< lognormal: ln X ~ N(mu, sigma)
  std::vector<double> values;        ///< choice
};

/// A key set to this axis's value as well (e.g. the platform's position
/// with the deployed length, so the tether starts at its rest length).
struct LinkedKey {
  std::string key, case_key;
  int component = -1;
  bool integer = false;
};

struct GridAxis {
  std::string key, case_key;
  int component = -1;
  bool integer = false;
  std::vector<double> values;
  std::vector<LinkedKey> links;  ///< [[grid]] link = ["platform.position[0]"]
};

enum class TetherModel { SingleSpring, Lumped };
const char* model_name(TetherModel m);

/// A named set of overrides run on every draw ([[variant]]): two controllers
/// compared on the same samples, as the two models are.
struct Variant {
  std::string name;
  std::vector<std::string> set;  ///< "key=value", applied after [campaign] set, before the draw
};

/// One run of every sample: a model under a variant. Without [[variant]]
/// tables there is one arm per model, named after it; with them, arm
/// "VARIANT.MODEL" for every variant and model, variants outermost.
struct Arm {
  TetherModel model = TetherModel::SingleSpring;
  int variant = -1;  ///< index into Campaign::variants, -1 without variants
  std::string name;
  /// The base case with arm_overrides() applied, read once (ParsedCase::overridden),
  /// and the overrides it was built from: a draw sets its typed values on it
  /// while the campaign's arm_overrides() are still these.
  std::optional<ParsedCase> base;
  std::vector<std::string> base_overrides;
};

/// Outcome of one run of a sample (stored as its integer value; the codes
/// never change, the campaign file names them in code order).
enum class Outcome : int {
  Captured = 0,
  SlackAfterCapture = 1,  ///< a slack event or all tether paid out ("slack_after_capture")
  Collision = 2,
  Rupture = 3,
  NotSettled = 4,
  Failed = 5,
  InvalidDraw = 6,
  AttachmentLost = 7,  ///< a rigid target's tether reached target.attachment_angle_limit
  TetherEnd = 8,       ///< all tether paid out ("tether_end")
  LongSlack = 9,       ///< a slack stretch longer than the criterion's ("slack_longer_than")
  LowTension = 10      ///< the target end's tension below the criterion's after its time ("min_tension_below")
};
inline constexpr int kOutcomes = 11;
const char* outcome_name(Outcome o);

/// What loses the capture ([campaign] loss): named conditions in order. A
/// run's outcome is the first condition that holds; else the first of
/// rupture, collision, attachment_lost that happened (named, not a loss);
/// else not_settled or captured. The capture is lost exactly when the
/// outcome is one of the conditions. The default is
/// ["rupture", "collision", "attachment_lost", "slack_after_capture"].
struct LossCriterion {
  struct Condition {
    Outcome outcome = Outcome::Captured;
    double value = std::numeric_limits<double>::quiet_NaN();  ///< slack_longer_than [s], min_tension_below [N]
    /// min_tension_below: from this time on [s]; NaN: from the end of the
    /// capture window (RunMetrics::capture_window_s).
    double after = std::numeric_limits<double>::quiet_NaN();
    /// min_tension_below: up to this time [s] instead (the capture itself); NaN: not given.
    double before = std::numeric_limits<double>::quiet_NaN();
  };
  std::vector<Condition> conditions;

  bool lost(Outcome o) const;
  /// The outcomes a run can have under it, in code order.
  std::vector<Outcome> outcomes() const;
  /// The criterion as its TOML array (the default's too).
  std::string text() const;
  /// In words, for the campaign file, `check` and `sweep --json`.
  std::string definition() const;
};
LossCriterion default_loss_criterion();

/// Which runs' time series a campaign file keeps ([campaign] keep): each
/// rule selects (sample, arm) pairs; a pair is kept once, for the first
/// rule that selects it. "first:K" every arm of samples 0..K-1; "lost" every
/// arm's runs whose outcome the loss criterion counts lost; "outcome:NAME"
/// the runs with that outcome; "worst:METRIC:K" and "least:METRIC:K" each
/// arm's K runs of largest (least) METRIC.
struct KeepRule {
  enum class Kind { First, Lost, Outcome, Worst, Least } kind = Kind::First;
  long long count = 0;               ///< first, worst, least
  Outcome outcome = Outcome::Captured;  ///< outcome
  size_t field = 0;                  ///< worst, least: metric_fields() index
  std::string text;                  ///< as written
};

/// How a campaign draws its samples ([campaign] method).
enum class Design {
  MonteCarlo,  ///< "monte_carlo": each sample's draws from Philox on (seed, sample, key)
  Sobol,       ///< "sobol": a Saltelli design of `samples` rows, samples (d + 2) runs (analysis/sobol.hpp)
  Subset       ///< "subset": subset simulation of the loss, `samples` runs a level, per arm (analysis/subset.hpp)
};

struct Campaign {
  std::string path;          ///< the campaign file
  std::string toml;          ///< its text
  std::string case_path;     ///< the base case, resolved against the campaign's directory
  std::string case_text;     ///< its text
  std::optional<ParsedCase> parsed_case;  ///< case_text parsed once: every sample's case is parsed_case->with(overrides)
  std::vector<std::string> case_set;  ///< [campaign] set: overrides of the base case
  long long samples = 1;     ///< Monte Carlo repeats per grid point; a Sobol design's rows; subset: runs a level
  Design design = Design::MonteCarlo;
  double level_probability = 0.1;  ///< subset: p0, the fraction of a level seeding the next
  int max_levels = 8;              ///< subset: levels at most, the first (plain draws) included
  double noise_hold = 0.8;         ///< subset: a candidate keeps its chain's sensor noise with this probability
  uint64_t seed = 1;
  std::vector<TetherModel> models;
  std::vector<Variant> variants;  ///< [[variant]]; empty: the case as given
  std::vector<Arm> arms;          ///< what each sample runs, in this order (see Arm)
  int lumped_segments = 50;
  long long keep_runs = 0;   ///< time series of the first K samples (kept as they finish): keep's largest "first:K"
  std::vector<KeepRule> keep;  ///< [campaign] keep (keep_runs = K is ["first:K"]), in order of priority
  double keep_limit_mb = 1024.0;  ///< [campaign] keep_limit_mb: the kept runs' bound on the campaign file [MiB]
  /// |delta v(t_end)| above this fraction of |delta v(0)| is not settled.
  double settle_fraction = kSettlingFraction;
  LossCriterion loss = default_loss_criterion();  ///< [campaign] loss
  std::vector<Dispersion> dispersions;
  std::vector<GridAxis> grid;
  std::map<std::string, Vec3> base_vectors;  ///< base-case values of the vector keys with a dispersed component

  long long grid_points() const;           ///< product of the axis sizes (1 without a grid)
  /// Runs a sample index can name per arm: the grid's samples, the Sobol
  /// design's runs, or the most a subset simulation can ask for
  /// (samples + (max_levels - 1) samples (1 - level_probability)).
  long long total_samples() const;
  /// The inputs of every sample, in order: dispersed keys, then grid keys.
  std::vector<std::string> input_names() const;
  /// Hash of what decides the datasets (campaign text, base case, samples, version), as hex;
  /// without the samples when `with_samples` is false.
  std::string hash(bool with_samples = true) const;
};

/// One key of a campaign file: its table ("campaign", "dispersion", "grid",
/// "variant"), name, range and meaning (`tethersim keys --campaign`).
struct CampaignKey {
  std::string table, key, range, meaning;
};
const std::vector<CampaignKey>& campaign_keys();
/// The keys a table takes (what the parser accepts, from campaign_keys()).
std::set<std::string> campaign_table_keys(const std::string& table);
/// campaign_keys() as a Markdown table.
std::string campaign_keys_markdown();

/// Reads and validates a campaign file; InputError (exit 2) names the file,
/// the key and what was expected. `samples_override` > 0 replaces [campaign] samples.
Campaign read_campaign(const std::string& path, long long samples_override = 0);
/// As read_campaign, from the campaign's text; `path` places its relative case path.
/// `case_text`, when given, is the base case's text (a merge rebuilds the campaign from its shards).
Campaign parse_campaign(const std::string& text, const std::string& path, long long samples_override = 0,
                        const std::string* case_text = nullptr);
/// Whether a TOML file is a campaign (has a [campaign] table).
bool is_campaign_file(const std::string& path);

/// A dispersion's value at standard-normal coordinate u: x = F^-1(Phi(u))
/// (normal and lognormal directly: mean + std u, exp(mu + sigma u)). What
/// subset simulation's points become.
double dispersion_at_normal(const Dispersion& d, double u);

/// The inputs of sample i (input_names() order) and its overrides of the base case.
struct Draw {
  long long grid_point = 0;
  std::vector<double> inputs;
  std::vector<KeySetting> settings;  ///< the keys it sets, typed (as text: setting_text)
};
Draw draw_sample(const Campaign& c, long long i);
/// The draw of sample i with its inputs set to `inputs` (input_names()
/// order; integer keys rounded): what sample i gives where its draws are
/// these values. The sensor-noise seed is sample i's unless dispersed.
Draw draw_at(const Campaign& c, long long i, std::vector<double> inputs);
/// The draw of run i of a subset simulation at standard-normal point u:
/// each dispersion at dispersion_at_normal(u_k), the noise seed run i's.
Draw draw_at_normal(const Campaign& c, long long i, const std::vector<double>& u);

/// Per-sample, per-model scalar results, by name (see metric_fields()).
struct MetricField {
  const char* name;
  const char* unit;
  std::function<double(const RunResult&)> get;
};
/// Metrics a campaign stores for every run: the `run --json` numbers and the
/// solver counters. One line each: JSON, HDF5 and statistics use this table.
const std::vector<MetricField>& metric_fields();

struct SampleResult {
  RunStatus status = RunStatus::Ok;
  Outcome outcome = Outcome::Failed;
  std::string message;
  std::vector<double> metrics;  ///< metric_fields() order; NaN when absent
  /// The loss criterion's margin (performance()); NaN when the run did not end.
  double performance = std::numeric_limits<double>::quiet_NaN();
};

/// The overrides of arm `a` on sample i, in the order they apply:
/// [campaign] set, the variant's set, the draw, the model's tether.segments.
std::vector<std::string> sample_overrides(const Campaign& c, long long i, const Arm& a);
/// The overrides of arm `a` that every sample shares: sample_overrides()
/// without the draw (no key of which they set).
std::vector<std::string> arm_overrides(const Campaign& c, const Arm& a);
/// The case of arm `a` on sample i: sample_overrides() applied to the base
/// case, with Case::toml when `with_text` (a case to be written), otherwise
/// the draw's typed values on the arm's base (ParsedCase::with_settings).
/// InputError for an invalid draw.
Case sample_case(const Campaign& c, long long i, const Arm& a, bool with_text);
/// sample_overrides() and sample_case() for any draw (draw_at()).
std::vector<std::string> draw_overrides(const Campaign& c, const Draw& d, const Arm& a);
Case draw_case(const Campaign& c, const Draw& d, const Arm& a, bool with_text);

/// Runs arm a on sample i: builds the case from the draw and classifies
/// the run. Never throws. `series` keeps the time series when asked.
/// `lift_wall_time`: no wall-time budget (a kept run run again: the budget
/// does not change a run's series, and a busy machine must not lose one).
SampleResult run_sample(const Campaign& c, long long i, const Arm& a, const std::atomic<bool>* cancel,
                        RunResult* series = nullptr, Case* case_out = nullptr, bool lift_wall_time = false);
/// run_sample() for any draw (draw_at()).
SampleResult run_draw(const Campaign& c, const Draw& d, const Arm& a, const std::atomic<bool>* cancel,
                      RunResult* series = nullptr, Case* case_out = nullptr, bool lift_wall_time = false);

/// Outcome of a finished run under the loss criterion (LossCriterion).
Outcome classify(const RunResult& r, const LossCriterion& loss, double settle_fraction);

/// A finished run's performance under the loss criterion: a continuous,
/// dimensionless margin, the least over the criterion's conditions of
///   rupture              safety_factor - 1 (fracture tension / peak tension - 1);
///   collision            (least separation - contact distance) / (initial separation - contact distance);
///   attachment_lost      1 - largest attachment angle / its limit;
///   slack_after_capture  the least of (least target-end tension after the first peak / the peak
///                        tension) and the tether_end margin;
///   tether_end           tether on the drum at the end / on it at the start;
///   not_settled          1 - |delta v(t_end)| / (settle_fraction |delta v(0)|);
///   slack_longer_than S  1 - longest slack / S after a slack, else 1 + the slack margin above;
///   min_tension_below N  least target-end tension from its time on (or up to `before`) / N - 1;
/// and at most 0 when the capture is lost (so lost implies <= 0; +inf when
/// no condition bounds it). What subset simulation steps down (campaign method "subset").
double performance(const RunResult& r, const Case& k, const LossCriterion& loss, double settle_fraction);
/// performance() in a sentence, for /samples/<arm>/performance@definition.
inline constexpr const char* kPerformanceDefinition =
    "the loss criterion's margin, dimensionless: the least over its conditions of rupture: safety factor - 1; "
    "collision: (least separation - contact distance) / (initial separation - contact distance); attachment_lost: "
    "1 - largest attachment angle / limit; slack_after_capture: least target-end tension after the first peak / the "
    "peak, or the tether_end margin; tether_end: tether on the drum at the end / at the start; not_settled: 1 - "
    "|delta v(t_end)| / (settle_fraction |delta v(0)|); slack_longer_than S: 1 - longest slack / S, or 1 + the slack "
    "margin before any slack; min_tension_below N: least tension from its time on (up to its 'before') / N - 1; at most 0 whenever "
    "the capture is lost; NaN for a run that did not end";

/// The loss of the capture of one arm from its outcome counts ([outcome]),
/// with its 95 % Wilson interval: among the runs that reached their end
/// (status 0: every outcome but failed and invalid_draw), the fraction whose
/// outcome `loss` counts lost. The campaign file, sweep --json and the
/// variant comparisons use this one definition.
Interval loss_of(const std::vector<long long>& counts, const LossCriterion& loss);
/// The runs that reached their end: the denominator of loss_of.
long long runs_ended(const std::vector<long long>& counts);

/// Variant b against the first variant (the reference), one model, on the
/// samples where both ran: the paired difference of the loss of the capture
/// and, per metric (metric_fields() order), the paired means.
struct VariantComparison {
  std::string name;      ///< "B_vs_A.MODEL"
  size_t arm_a = 0, arm_b = 0;
  PairedProportions loss;
  std::vector<double> mean_a, mean_b;  ///< over the pairs where both values are finite
};
/// The comparisons of a campaign's variants (names and arms), not computed.
std::vector<VariantComparison> variant_pairs(const Campaign& c);
std::vector<VariantComparison> compare_variants(const Campaign& c, const std::vector<std::vector<SampleResult>>& rows);

/// One finished sample: its results per arm and, when kept, the time series.
struct FinishedSample {
  long long index = 0;
  std::vector<SampleResult> row;                   ///< [arm]
  std::vector<std::pair<Case, RunResult>> series;  ///< [arm] when kept, else empty
};

/// Runs every arm of sample i into `out` (the series too when `keep`).
/// Returns false when `cancel` interrupted a run (`out` is then incomplete).
bool run_sample_row(const Campaign& c, long long i, const std::atomic<bool>* cancel, bool keep, FinishedSample& out);

/// What a distributor reports: whether it stopped before every sample ran,
/// and why when the reason is not the user's interrupt (a lost rank).
struct Distributed {
  bool interrupted = false;
  std::string note;
};

/// Spreads a sweep's samples over workers: runs `todo` and calls `finished`
/// once per finished sample, never two calls at a time; stops handing out
/// samples when `stop` is set. The default runs OpenMP threads in this
/// process; the MPI build adds one over ranks (campaign/mpi_sweep.hpp).
using Distributor = std::function<Distributed(const std::vector<long long>& todo, const std::atomic<bool>& stop,
                                              const std::function<void(FinishedSample&&)>& finished)>;

struct SweepOptions {
  std::string output;              ///< OUT.h5; the checkpoint is OUT.h5.partial
  int threads = 1;
  bool resume = false;
  bool force = false;  ///< start anew over an existing checkpoint (discarding it)
  long long range_begin = 0, range_end = -1;  ///< samples [begin, end); end -1 = all
  double checkpoint_interval_s = 5.0;  ///< seconds between syncs of the checkpoint to disk (records are appended at once)
  const std::atomic<bool>* cancel = nullptr;
  /// Progress: (done, total, failures so far, elapsed s); may be empty.
  std::function<void(long long, long long, long long, double)> progress;
  /// Where the samples run; empty: `threads` OpenMP threads of this process.
  Distributor distribute;
};

struct SweepSummary {
  long long total = 0, done = 0, run_now = 0;
  double wall_time_s = 0.0;
  bool interrupted = false;
  std::string interruption;  ///< why, when not the user's interrupt (a lost rank)
  int peer_error = 0;        ///< MPI ranks > 0: rank 0's exit code when it failed before the samples started
  std::vector<std::vector<long long>> counts;  ///< [arm][outcome]
  std::vector<VariantComparison> comparisons;  ///< with two or more variants
  std::vector<std::vector<Summary>> metrics;   ///< [arm][metric_fields()], when the campaign file was written
  std::vector<SubsetResult> rare;              ///< [arm], method "subset" (without its points)
};

/// How /statistics and `sweep --json` give a quantile's interval.
inline constexpr const char* kQuantileIntervalMethod =
    "distribution-free 95 % interval of each percentile: the order statistics x_(l), x_(u) whose coverage "
    "P(l <= B < u), B ~ Binomial(n, q), is at least 0.95 with each tail at most 0.025; NaN (null) where n is "
    "too small for one";

/// Runs (or resumes) the campaign with OpenMP over samples and writes the
/// campaign file. Interrupted: keeps a resumable checkpoint and says so.
SweepSummary run_sweep(const Campaign& c, const SweepOptions& opt);

/// Joins shard files (`sweep --range`) of one campaign into the file a single
/// run writes: InputError when they belong to different campaigns, overlap,
/// leave samples out, or are not complete (each named). Any order.
SweepSummary merge_shards(const std::vector<std::string>& shards, const std::string& output,
                          const std::atomic<bool>* cancel = nullptr);

}  // namespace tethersim
