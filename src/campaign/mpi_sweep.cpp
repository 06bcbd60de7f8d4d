// Campaigns over MPI ranks: rank 0 coordinates and writes, every rank runs
// samples on its threads. Only the thread that made the MpiSession calls MPI
// (MPI_THREAD_FUNNELED): it is OpenMP thread 0 of a region whose other
// threads run samples.
#include "tethersim/campaign/mpi_sweep.hpp"

#include <cstdlib>
#include <string>

#include "tethersim/errors.hpp"
#include "tethersim/campaign/checkpoint.hpp"

#if TETHERSIM_HAVE_MPI
#include <mpi.h>
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>
#endif

namespace tethersim {

namespace {
int env_int(const char* name, int fallback) {
  const char* v = std::getenv(name);
  if (!v || !*v) return fallback;
  char* end = nullptr;
  const long x = std::strtol(v, &end, 10);
  return (*end == '\0' && x >= 0 && x < (1L << 30)) ? static_cast<int>(x) : fallback;
}
}  // namespace

LaunchedAs launched_as() {
  LaunchedAs l;
  // Open MPI's mpirun; then the PMI variables of MPICH's Hydra and Slurm's srun --mpi.
  for (auto [rank, size] : {std::pair{"OMPI_COMM_WORLD_RANK", "OMPI_COMM_WORLD_SIZE"}, {"PMI_RANK", "PMI_SIZE"}}) {
    const int s = env_int(size, 0);
    if (s > 0) return {env_int(rank, 0), s};
  }
  return l;
}

#if !TETHERSIM_HAVE_MPI

bool mpi_built() { return false; }
MpiSession::MpiSession(int*, char***) {
  throw RunError("this tethersim was built without MPI; rebuild with cmake -DTETHERSIM_MPI=ON");
}
MpiSession::~MpiSession() = default;
void MpiSession::abort(int code) const { std::exit(code); }
void MpiSession::release_peers(int) const {}
bool MpiSession::failed() const { return false; }
SweepSummary run_sweep_mpi(const Campaign&, const SweepOptions&, const MpiSession&) {
  throw RunError("this tethersim was built without MPI; rebuild with cmake -DTETHERSIM_MPI=ON");
}

#else

bool mpi_built() { return true; }

MpiSession::MpiSession(int* argc, char*** argv) {
  int provided = 0;
  if (MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided) != MPI_SUCCESS)
    throw RunError("MPI_Init_thread failed");
  if (provided < MPI_THREAD_FUNNELED) {
    MPI_Finalize();
    throw RunError("the MPI library does not allow threads (MPI_THREAD_FUNNELED)");
  }
  MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
}

MpiSession::~MpiSession() {
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (!finalized) MPI_Finalize();
}

namespace {

// Messages. Rank 0 starts the others (kStart: 0 go, else the exit code it
// failed with); rank r > 0 asks for samples (kRequest: how many it can
// take), rank 0 answers with indices (kAssign: none = no more), r sends
// each finished row (kResult) and, at the end, whether it was interrupted (kDone).
constexpr int kStart = 0, kRequest = 1, kAssign = 2, kResult = 3, kDone = 4;
std::atomic<bool> g_mpi_failed{false};
constexpr auto kPoll = std::chrono::microseconds(500);
/// After an interrupt, how long rank 0 waits for the other ranks to stop
/// before it writes the checkpoint without them. Their running samples stop
/// within one integrator step of the signal (milliseconds); Open MPI's mpirun
/// kills every rank 1 s after it forwards the signal (odls_base_sigkill_timeout),
/// and the checkpoint must be written before that.
constexpr double kStopWaitS = 0.5;

void check(int rc, const std::string& what) {
  if (rc == MPI_SUCCESS) return;
  g_mpi_failed = true;
  char text[MPI_MAX_ERROR_STRING];
  int len = 0;
  MPI_Error_string(rc, text, &len);
  throw RunError("MPI: " + what + ": " + std::string(text, static_cast<size_t>(len)) +
                 " (a rank or its node is lost?)");
}

/// A finished row as bytes: index, then per model status, outcome, metrics,
/// performance and message. Doubles travel as their bytes, so rank 0 stores exactly what
/// the running rank computed.
class Packer {
 public:
  template <class T>
  void put(const T& v) {
    const char* p = reinterpret_cast<const char*>(&v);
    bytes.insert(bytes.end(), p, p + sizeof(T));
  }
  void put(const std::string& s) {
    put(static_cast<long long>(s.size()));
    bytes.insert(bytes.end(), s.begin(), s.end());
  }
  std::vector<char> bytes;
};

class Unpacker {
 public:
  explicit Unpacker(const std::vector<char>& b) : b_(b) {}
  template <class T>
  T get() {
    need(sizeof(T));
    T v;
    std::memcpy(&v, b_.data() + at_, sizeof(T));
    at_ += sizeof(T);
    return v;
  }
  std::string get_string() {
    const auto n = get<long long>();
    if (n < 0) throw RunError("MPI: damaged result message");
    need(static_cast<size_t>(n));
    std::string s(b_.data() + at_, static_cast<size_t>(n));
    at_ += static_cast<size_t>(n);
    return s;
  }

 private:
  void need(size_t n) const {
    if (at_ + n > b_.size()) throw RunError("MPI: damaged result message (truncated)");
  }
  const std::vector<char>& b_;
  size_t at_ = 0;
};

std::vector<char> encode(const FinishedSample& f) {
  Packer p;
  p.put(f.index);
  p.put(static_cast<long long>(f.row.size()));
  for (const SampleResult& r : f.row) {
    p.put(static_cast<int>(r.status));
    p.put(static_cast<int>(r.outcome));
    p.put(static_cast<long long>(r.metrics.size()));
    for (double v : r.metrics) p.put(v);
    p.put(r.performance);
    p.put(r.message);
  }
  return std::move(p.bytes);
}

FinishedSample decode(const std::vector<char>& bytes, const Campaign& c) {
  Unpacker u(bytes);
  FinishedSample f;
  f.index = u.get<long long>();
  const auto models = u.get<long long>();
  if (f.index < 0 || f.index >= c.total_samples() || models != static_cast<long long>(c.arms.size()))
    throw RunError("MPI: a result message of another campaign or version");
  f.row.resize(static_cast<size_t>(models));
  for (SampleResult& r : f.row) {
    r.status = static_cast<RunStatus>(u.get<int>());
    r.outcome = static_cast<Outcome>(u.get<int>());
    const auto k = u.get<long long>();
    if (k != static_cast<long long>(metric_fields().size())) throw RunError("MPI: a result message of another version");
    r.metrics.resize(static_cast<size_t>(k));
    for (double& v : r.metrics) v = u.get<double>();
    r.performance = u.get<double>();
    r.message = u.get_string();
    try {
      check_sample_result(r, metric_fields().size(), "MPI: sample " + std::to_string(f.index));
    } catch (const InputError& e) {
      throw RunError(std::string(e.what()) + " (a damaged result message)");
    }
  }
  return f;
}

/// The samples waiting for this rank's threads, and how many run now.
class LocalQueue {
 public:
  /// The next sample for a thread; none when the queue is closed and empty.
  std::optional<long long> take() {
    std::unique_lock<std::mutex> l(m_);
    cv_.wait(l, [&] { return !pending_.empty() || closed_; });
    if (pending_.empty()) return std::nullopt;
    const long long i = pending_.front();
    pending_.pop_front();
    ++busy_;
    return i;
  }
  void finish() {
    std::lock_guard<std::mutex> l(m_);
    --busy_;
  }
  /// Free thread slots: threads minus waiting and running samples.
  int idle(int threads) {
    std::lock_guard<std::mutex> l(m_);
    return closed_ ? 0 : threads - busy_ - static_cast<int>(pending_.size());
  }
  void add(const std::vector<long long>& v) {
    {
      std::lock_guard<std::mutex> l(m_);
      pending_.insert(pending_.end(), v.begin(), v.end());
    }
    cv_.notify_all();
  }
  /// No more samples: the threads end once the waiting ones ran (or at once with `drop`).
  void close(bool drop) {
    {
      std::lock_guard<std::mutex> l(m_);
      closed_ = true;
      if (drop) pending_.clear();
    }
    cv_.notify_all();
  }
  bool drained() {
    std::lock_guard<std::mutex> l(m_);
    return closed_ && pending_.empty() && busy_ == 0;
  }

 private:
  std::mutex m_;
  std::condition_variable cv_;
  std::deque<long long> pending_;
  int busy_ = 0;
  bool closed_ = false;
};

/// A thread's loop: run the samples the queue gives, hand each to `done`.
void run_queue(const Campaign& c, LocalQueue& q, bool keep_series, const std::atomic<bool>* cancel,
               std::atomic<bool>& interrupted, const std::function<void(FinishedSample&&)>& done) {
  while (const auto i = q.take()) {
    FinishedSample f;
    if (run_sample_row(c, *i, cancel, keep_series && *i < c.keep_runs, f))
      done(std::move(f));
    else
      interrupted = true;
    q.finish();
  }
}

bool cancelled(const std::atomic<bool>* cancel) { return cancel && cancel->load(); }

/// Waits for a message of rank 0 with `tag`, sleeping between probes (a
/// blocking receive would spin a core for as long as it waits).
MPI_Status wait_for_rank0(int tag, const char* what) {
  int flag = 0;
  MPI_Status st;
  for (;;) {
    check(MPI_Iprobe(0, tag, MPI_COMM_WORLD, &flag, &st), what);
    if (flag) return st;
    std::this_thread::sleep_for(kPoll);
  }
}

/// Ranks > 0: waits for rank 0's start message; returns its code.
int wait_for_start() {
  wait_for_rank0(kStart, "waiting for rank 0 to start");
  int code = 0;
  check(MPI_Recv(&code, 1, MPI_INT, 0, kStart, MPI_COMM_WORLD, MPI_STATUS_IGNORE), "receiving the start");
  return code;
}

}  // namespace

void MpiSession::abort(int code) const {
  MPI_Abort(MPI_COMM_WORLD, code);
  std::exit(code);
}

void MpiSession::release_peers(int code) const {
  if (rank_ != 0 || released_) return;
  released_ = true;
  for (int r = 1; r < size_; ++r) check(MPI_Send(&code, 1, MPI_INT, r, kStart, MPI_COMM_WORLD), "starting rank " + std::to_string(r));
}

bool MpiSession::failed() const { return g_mpi_failed.load(); }

namespace {

/// Rank 0's side of the exchange, run by its thread 0: the samples not yet
/// given (kept ones first to its own threads, the rest first to the other
/// ranks), the ranks still running, and the stop.
class Coordinator {
 public:
  Coordinator(const Campaign& c, const std::vector<long long>& todo, int threads, int ranks, LocalQueue& q,
              std::atomic<bool>& interrupted, const std::function<void(FinishedSample&&)>& deliver)
      : c_(c), threads_(threads), ranks_(ranks), q_(q), interrupted_(interrupted), deliver_(deliver),
        running_(static_cast<size_t>(ranks), 1), live_(ranks - 1) {
    // Samples whose time series the file keeps run here when they can:
    // a kept sample run on another rank is run again for its series.
    for (long long i : todo) (i < c.keep_runs ? kept_ : rest_).push_back(i);
  }

  /// Until every rank has ended and the local queue is drained, or the
  /// ranks did not stop kStopWaitS after an interrupt (the note says which).
  void run(const std::atomic<bool>* cancel, const std::atomic<bool>& stop, Distributed& out) {
    for (;;) {
      if (!stopping_ && (stop.load() || cancelled(cancel) || interrupted_.load())) {
        stopping_ = true;
        stop_deadline_ = std::chrono::steady_clock::now() +
                         std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                             std::chrono::duration<double>(kStopWaitS));
        q_.close(cancelled(cancel));
      }
      if (!stopping_) {
        q_.add(give(q_.idle(threads_), true));
        if (kept_.empty() && rest_.empty()) q_.close(false);
      }
      int flag = 0;
      MPI_Status st;
      check(MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &st), "waiting for the ranks");
      if (flag) {
        answer(st);
        continue;
      }
      if (live_ == 0 && q_.drained()) break;
      if (stopping_ && cancelled(cancel) && std::chrono::steady_clock::now() > stop_deadline_) {
        out.note = lost_ranks();
        interrupted_ = true;
        break;
      }
      std::this_thread::sleep_for(kPoll);
    }
  }

 private:
  /// Up to `want` samples, from the kept ones first when `local`.
  std::vector<long long> give(int want, bool local) {
    std::vector<long long> v;
    auto& first = local ? kept_ : rest_;
    auto& second = local ? rest_ : kept_;
    for (; !stopping_ && want > 0 && !(first.empty() && second.empty()); --want) {
      auto& from = first.empty() ? second : first;
      v.push_back(from.front());
      from.pop_front();
    }
    return v;
  }

  /// One message of another rank: a request for samples, a result, its end.
  void answer(const MPI_Status& st) {
    const int from = st.MPI_SOURCE;
    if (st.MPI_TAG == kRequest) {
      int want = 0;
      check(MPI_Recv(&want, 1, MPI_INT, from, kRequest, MPI_COMM_WORLD, MPI_STATUS_IGNORE),
            "receiving a request of rank " + std::to_string(from));
      const std::vector<long long> v = give(want, false);
      check(MPI_Send(v.data(), static_cast<int>(v.size()), MPI_LONG_LONG, from, kAssign, MPI_COMM_WORLD),
            "sending samples to rank " + std::to_string(from));
    } else if (st.MPI_TAG == kResult) {
      int n = 0;
      MPI_Get_count(&st, MPI_BYTE, &n);
      std::vector<char> bytes(static_cast<size_t>(n));
      check(MPI_Recv(bytes.data(), n, MPI_BYTE, from, kResult, MPI_COMM_WORLD, MPI_STATUS_IGNORE),
            "receiving a result of rank " + std::to_string(from));
      deliver_(decode(bytes, c_));
    } else if (st.MPI_TAG == kDone) {
      int was_interrupted = 0;
      check(MPI_Recv(&was_interrupted, 1, MPI_INT, from, kDone, MPI_COMM_WORLD, MPI_STATUS_IGNORE),
            "receiving the end of rank " + std::to_string(from));
      if (was_interrupted) interrupted_ = true;
      if (running_[static_cast<size_t>(from)]) --live_;
      running_[static_cast<size_t>(from)] = 0;
    }
  }

  std::string lost_ranks() const {
    std::string lost;
    for (int r = 1; r < ranks_; ++r)
      if (running_[static_cast<size_t>(r)]) lost += (lost.empty() ? "" : ", ") + std::to_string(r);
    return (lost.find(',') == std::string::npos ? "rank " : "ranks ") + lost + " had not stopped " +
           std::to_string(kStopWaitS).substr(0, 3) + " s later: lost?";
  }

  const Campaign& c_;
  int threads_, ranks_;
  LocalQueue& q_;
  std::atomic<bool>& interrupted_;
  const std::function<void(FinishedSample&&)>& deliver_;
  std::deque<long long> kept_, rest_;
  std::vector<char> running_;
  int live_;
  bool stopping_ = false;
  std::chrono::steady_clock::time_point stop_deadline_{};
};

/// Rank 0's distributor: feeds its own threads and answers the other ranks.
Distributed coordinate(const Campaign& c, const std::vector<long long>& todo, int threads, const MpiSession& mpi,
                       const std::atomic<bool>* cancel, const std::atomic<bool>& stop,
                       const std::function<void(FinishedSample&&)>& finished) {
  mpi.release_peers(0);
  LocalQueue q;
  std::mutex sink;
  std::atomic<bool> interrupted{false};
  const std::function<void(FinishedSample&&)> deliver = [&](FinishedSample&& f) {
    std::lock_guard<std::mutex> l(sink);
    finished(std::move(f));
  };
  Distributed out;
  std::exception_ptr error;
#pragma omp parallel num_threads(threads + 1)
  {
    if (omp_get_thread_num() != 0) {
      run_queue(c, q, true, cancel, interrupted, deliver);
    } else {
      try {
        Coordinator(c, todo, threads, mpi.size(), q, interrupted, deliver).run(cancel, stop, out);
      } catch (...) {
        error = std::current_exception();
        interrupted = true;
      }
      q.close(true);
    }
  }
  if (error) std::rethrow_exception(error);
  out.interrupted = interrupted.load();
  return out;
}

/// A rank > 0's side of the exchange, run by its thread 0: results out to
/// rank 0 as they finish, requests for as many samples as threads are idle.
class Worker {
 public:
  Worker(int threads, LocalQueue& q, std::mutex& outbox_mutex, std::vector<std::vector<char>>& outbox)
      : threads_(threads), q_(q), outbox_mutex_(outbox_mutex), outbox_(outbox) {}

  /// Until rank 0 has no more samples and every result is sent.
  void run(const std::atomic<bool>* cancel, const std::atomic<bool>& interrupted) {
    for (;;) {
      bool worked = send_results();
      if (!no_more_ && cancelled(cancel)) {
        no_more_ = true;
        q_.close(true);
      }
      const int idle = no_more_ ? 0 : q_.idle(threads_);
      if (idle > 0) {
        request(idle);
        worked = true;
      }
      if (no_more_ && q_.drained()) {
        std::lock_guard<std::mutex> l(outbox_mutex_);
        if (outbox_.empty()) break;
        continue;
      }
      if (!worked) std::this_thread::sleep_for(kPoll);
    }
    int was_interrupted = interrupted.load() ? 1 : 0;
    check(MPI_Send(&was_interrupted, 1, MPI_INT, 0, kDone, MPI_COMM_WORLD), "telling rank 0 the end");
  }

 private:
  /// Sends the finished samples' results; whether there were any.
  bool send_results() {
    std::vector<std::vector<char>> send;
    {
      std::lock_guard<std::mutex> l(outbox_mutex_);
      send.swap(outbox_);
    }
    for (const auto& b : send)
      check(MPI_Send(b.data(), static_cast<int>(b.size()), MPI_BYTE, 0, kResult, MPI_COMM_WORLD),
            "sending a result to rank 0");
    return !send.empty();
  }

  /// Asks rank 0 for `idle` samples; none back: there are no more.
  void request(int idle) {
    check(MPI_Send(&idle, 1, MPI_INT, 0, kRequest, MPI_COMM_WORLD), "asking rank 0 for samples");
    MPI_Status st = wait_for_rank0(kAssign, "waiting for rank 0");
    int n = 0;
    MPI_Get_count(&st, MPI_LONG_LONG, &n);
    std::vector<long long> v(static_cast<size_t>(n));
    check(MPI_Recv(v.data(), n, MPI_LONG_LONG, 0, kAssign, MPI_COMM_WORLD, MPI_STATUS_IGNORE),
          "receiving samples from rank 0");
    if (v.empty()) {
      no_more_ = true;
      q_.close(false);
    } else {
      q_.add(v);
    }
  }

  int threads_;
  LocalQueue& q_;
  std::mutex& outbox_mutex_;
  std::vector<std::vector<char>>& outbox_;
  bool no_more_ = false;
};

}  // namespace

SweepSummary run_sweep_mpi(const Campaign& c, const SweepOptions& opt_in, const MpiSession& mpi) {
  const int threads = std::max(1, opt_in.threads);
  if (mpi.rank() == 0) {
    SweepOptions opt = opt_in;
    opt.distribute = [&](const std::vector<long long>& todo, const std::atomic<bool>& stop,
                         const std::function<void(FinishedSample&&)>& finished) {
      return coordinate(c, todo, threads, mpi, opt.cancel, stop, finished);
    };
    return run_sweep(c, opt);
  }

  // Ranks > 0: wait for rank 0 to start (or to fail), then run what it hands out.
  SweepSummary sum;
  const int go = wait_for_start();
  if (go != 0) {
    sum.peer_error = go;
    return sum;
  }
  LocalQueue q;
  std::mutex outbox_mutex;
  std::vector<std::vector<char>> outbox;
  std::atomic<bool> interrupted{false};
  std::atomic<long long> ran{0};
  std::exception_ptr error;
  auto keep = [&](FinishedSample&& f) {
    std::vector<char> bytes = encode(f);
    std::lock_guard<std::mutex> l(outbox_mutex);
    outbox.push_back(std::move(bytes));
    ++ran;
  };
#pragma omp parallel num_threads(threads + 1)
  {
    if (omp_get_thread_num() != 0) {
      run_queue(c, q, false, opt_in.cancel, interrupted, keep);
    } else {
      try {
        Worker(threads, q, outbox_mutex, outbox).run(opt_in.cancel, interrupted);
      } catch (...) {
        error = std::current_exception();
      }
      q.close(true);
    }
  }
  if (error) std::rethrow_exception(error);
  sum.run_now = ran.load();
  sum.interrupted = interrupted.load();
  return sum;
}

#endif

}  // namespace tethersim
