// Sweep cases: the safety judgment, one case's evaluation, the journal and
// the thread pool. The criteria and the journal's layout are specified in
// docs/sweep.md ("Safety judgment", "Journal and resume").
#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <exception>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>

#include "storesep/core/simulation.hpp"
#include "storesep/sweep/sweep.hpp"

namespace storesep::sweep {

using core::AeroSource;
using core::Column;
using core::Deck;
using core::DeckError;
using core::IntegrationConfig;
using core::kNumColumns;
using core::RecordHeader;
using core::RecordSink;
using core::RunConfig;
using core::Simulation;
using core::StateSnapshot;
using core::StoreConfig;
using core::Termination;
using core::TrajectoryPoint;
using core::Vec3;

// ---------------------------------------------------------------------------
// Safety judgment.

const char* CaseStatusName(std::uint32_t failed) {
  if (failed == 0) return "safe";
  if (failed & kFailInvalid) return "invalid";
  if (failed & kFailAbnormal) return "abnormal";
  if (failed & kFailClearance) return "clearance";
  if (failed & kFailAttitude) return "attitude";
  return "return";
}

namespace {

/// Distance from point x to an axis-aligned box (0 inside), ft.
double PointBoxDistance(const Vec3& x, const AircraftBox& box) {
  const Vec3 outside = (box.min_P_ft - x).cwiseMax(x - box.max_P_ft).cwiseMax(0.0);
  return outside.norm();
}

/// Iterations of the ternary search along the store axis: each keeps 2/3 of
/// the interval, so 80 reach (2/3)^80 = 8e-15 of the store length.
constexpr int kSegmentSearchIterations = 80;

/// Distance from the segment a-b to a box. The distance to a convex set is a
/// convex function of the point, hence of the parameter along the segment:
/// a ternary search finds its minimum.
double SegmentBoxDistance(const Vec3& a, const Vec3& b, const AircraftBox& box) {
  double lo = 0.0, hi = 1.0;
  for (int i = 0; i < kSegmentSearchIterations; ++i) {
    const double m1 = lo + (hi - lo) / 3.0, m2 = hi - (hi - lo) / 3.0;
    if (PointBoxDistance(a + m1 * (b - a), box) <= PointBoxDistance(a + m2 * (b - a), box)) {
      hi = m2;
    } else {
      lo = m1;
    }
  }
  const double s = 0.5 * (lo + hi);
  return std::min({PointBoxDistance(a, box), PointBoxDistance(b, box),
                   PointBoxDistance(a + s * (b - a), box)});
}

Vec3 Columns3(const TrajectoryPoint& p, Column first) {
  const auto i = static_cast<std::size_t>(first);
  return Vec3(p.values[i], p.values[i + 1], p.values[i + 2]);
}

/// Points within this of clearance_time_s count as at or after it: the
/// recorded times are multiples of dt and carry roundoff (s).
constexpr double kTimeSlack_s = 1e-9;

}  // namespace

SafetyJudge::SafetyJudge(const SafetyCriteria& criteria, const StoreConfig& store)
    : c_(criteria),
      nose0_P_ft_(store.x_cg_ft, 0.0, 0.0),
      tail0_P_ft_(store.x_cg_ft - store.length_ft, 0.0, 0.0) {}

double SafetyJudge::Clearance(const TrajectoryPoint& p) const {
  const Vec3 d_nose = Columns3(p, Column::kNoseXP), d_tail = Columns3(p, Column::kTailXP);
  if (c_.aircraft.empty()) {
    // Separation from carriage: the least displacement of nose, cg and tail.
    return std::min({Columns3(p, Column::kXP).norm(), d_nose.norm(), d_tail.norm()});
  }
  const Vec3 nose = nose0_P_ft_ + d_nose, tail = tail0_P_ft_ + d_tail;
  double c = std::numeric_limits<double>::infinity();
  for (const AircraftBox& box : c_.aircraft) c = std::min(c, SegmentBoxDistance(nose, tail, box));
  return c - c_.store_radius_ft;
}

void SafetyJudge::Add(const TrajectoryPoint& p) {
  const double t = p[Column::kT];
  const double c = Clearance(p);
  ++points_;
  last_t_ = t;
  last_c_ = c;
  last_sep_ = std::min({Columns3(p, Column::kXP).norm(), Columns3(p, Column::kNoseXP).norm(),
                        Columns3(p, Column::kTailXP).norm()});
  if (t >= c_.clearance_time_s - kTimeSlack_s && c < min_c_) {
    min_c_ = c;
    t_min_c_ = t;
  }
  const std::array<double, 3> attitude = {p[Column::kThetaP], p[Column::kPsiP], p[Column::kPhiP]};
  const std::array<std::optional<double>, 3> limit = {c_.max_pitch_deg, c_.max_yaw_deg,
                                                      c_.max_roll_deg};
  for (int i = 0; i < 3; ++i) {
    if (std::abs(attitude[i]) > std::abs(peak_[i])) peak_[i] = attitude[i];
    if (limit[i] && !attitude_failed_[i] && std::abs(attitude[i]) > *limit[i]) {
      attitude_failed_[i] = true;
      t_attitude_[i] = t;
    }
  }
  const double z = p[Column::kZP];
  lowest_z_ft_ = std::max(lowest_z_ft_, z);
  const double rise = lowest_z_ft_ - z;
  if (rise > worst_return_ft_) {
    if (worst_return_ft_ <= c_.return_tolerance_ft && rise > c_.return_tolerance_ft) t_return_s_ = t;
    worst_return_ft_ = rise;
  }
}

void SafetyJudge::Finish(const Termination& termination, CaseResult* r) const {
  r->points = points_;
  r->t_end_s = last_t_;
  r->termination = TerminationKindName(termination.kind);
  r->final_separation_ft = last_sep_;
  r->peak_pitch_deg = peak_[0];
  r->peak_yaw_deg = peak_[1];
  r->peak_roll_deg = peak_[2];
  // A run that ended before clearance_time_s is judged at its last point.
  const bool window = !std::isnan(t_min_c_);
  r->miss_distance_ft = window ? min_c_ : last_c_;
  r->t_closest_approach_s = window ? t_min_c_ : last_t_;
  r->failed = 0;
  std::vector<std::string> why;
  if (!IsNormalTermination(termination.kind)) {
    r->failed |= kFailAbnormal;
    why.push_back(fmt::format("the run ended abnormally: {}", termination.reason));
  }
  if (c_.clearance_ft && r->miss_distance_ft < *c_.clearance_ft) {
    r->failed |= kFailClearance;
    why.push_back(fmt::format("clearance {:.3f} ft below {:.3f} ft at t = {:.4f} s",
                              r->miss_distance_ft, *c_.clearance_ft, r->t_closest_approach_s));
  }
  static constexpr const char* kAxis[3] = {"pitch", "yaw", "roll"};
  const std::array<std::optional<double>, 3> limit = {c_.max_pitch_deg, c_.max_yaw_deg,
                                                      c_.max_roll_deg};
  for (int i = 0; i < 3; ++i) {
    if (!attitude_failed_[i]) continue;
    r->failed |= kFailAttitude;
    why.push_back(fmt::format("{} passed {:.2f} deg at t = {:.4f} s (peak {:+.2f} deg)", kAxis[i],
                              *limit[i], t_attitude_[i], peak_[i]));
  }
  if (c_.no_return && worst_return_ft_ > c_.return_tolerance_ft) {
    r->failed |= kFailReturn;
    why.push_back(fmt::format("the cg rose {:.3f} ft back toward the aircraft (from t = {:.4f} s)",
                              worst_return_ft_, t_return_s_));
  }
  r->reason.clear();
  for (const std::string& w : why) r->reason += (r->reason.empty() ? "" : "; ") + w;
  if (r->reason.empty()) r->reason = "safe";
}

// ---------------------------------------------------------------------------
// One case.

namespace {

/// Feeds the judge and keeps the points (rows of kNumColumns).
class CaseSink final : public RecordSink {
 public:
  CaseSink(SafetyJudge* judge, std::vector<double>* rows) : judge_(judge), rows_(rows) {}
  void Begin(const RecordHeader&) override {}
  void Append(const TrajectoryPoint& point) override {
    judge_->Add(point);
    rows_->insert(rows_->end(), point.values.begin(), point.values.end());
  }
  void Finish(const Termination& termination, const StateSnapshot&) override {
    termination_ = termination;
  }
  const Termination& termination() const { return termination_; }

 private:
  SafetyJudge* judge_;
  std::vector<double>* rows_;
  Termination termination_;
};

void Invalid(CaseResult* r, const std::string& what) {
  r->failed = kFailInvalid;
  r->reason = "invalid case: " + what;
  r->termination = "none";
}

}  // namespace

CaseEvaluator::CaseEvaluator(const Study& study, AeroFactory factory)
    : study_(study), factory_(std::move(factory)) {}

CaseResult CaseEvaluator::Evaluate(std::int64_t case_index) {
  CaseResult r;
  r.case_index = case_index;
  r.inputs = CaseInputs(study_, case_index);
  Deck deck;
  try {
    deck = CaseDeck(study_, case_index, r.inputs);
  } catch (const DeckError& e) {
    Invalid(&r, e.what());
    return r;
  }
  std::unique_ptr<AeroSource> per_case;
  const AeroSource* source = nullptr;
  if (study_.varies_aero) {
    try {
      per_case = factory_(deck.config);
    } catch (const std::runtime_error& e) {
      Invalid(&r, e.what());
      return r;
    }
    source = per_case.get();
  } else {
    // One source a worker, built from the base decks; a failure here is the
    // study's, not the case's, and stops the sweep.
    if (!base_source_) base_source_ = factory_(study_.base.config);
    source = base_source_.get();
  }
  const IntegrationConfig& ic = deck.config.integration;
  const double cycle_s = ic.record_every_step ? ic.dt_s : ic.dt_s * ic.kint;
  r.trajectory.reserve(static_cast<std::size_t>(
                           std::max(0.0, deck.config.termination.t_final_s / cycle_s) + 3) *
                       kNumColumns);
  SafetyJudge judge(study_.safety, deck.config.store);
  CaseSink sink(&judge, &r.trajectory);
  try {
    Simulation sim(deck.config, *source);
    sim.Run(&sink, RecordHeader{});
  } catch (const DeckError& e) {
    Invalid(&r, e.what());
    r.trajectory.clear();
    return r;
  } catch (const std::invalid_argument& e) {  // settings an integrator or module refused
    Invalid(&r, e.what());
    r.trajectory.clear();
    return r;
  }
  judge.Finish(sink.termination(), &r);
  return r;
}

bool KeepsTrajectory(const Study& study, const CaseResult& result) {
  const SweepOutput& o = study.output;
  if (std::find(o.selected.begin(), o.selected.end(), result.case_index) != o.selected.end()) {
    return true;
  }
  return o.keep == KeepTrajectories::kAll ||
         (o.keep == KeepTrajectories::kFailing && !result.safe());
}

// ---------------------------------------------------------------------------
// Journal: per-rank append-only files of checksummed case records.

namespace {

/// "SSWPCASE" as a little-endian word: the start of every journal record.
constexpr std::uint64_t kRecordMagic = 0x4553414350575353ull;
constexpr const char* kFingerprintFile = "study.fingerprint";

std::uint64_t Fnv1a(const char* data, std::size_t n) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (std::size_t i = 0; i < n; ++i) h = (h ^ static_cast<unsigned char>(data[i])) * 0x100000001b3ull;
  return h;
}

class Writer {
 public:
  template <typename T>
  void Put(const T& v) {
    const char* p = reinterpret_cast<const char*>(&v);
    bytes_.insert(bytes_.end(), p, p + sizeof(T));
  }
  void PutString(const std::string& s) {
    Put<std::uint64_t>(s.size());
    bytes_.insert(bytes_.end(), s.begin(), s.end());
  }
  void PutDoubles(const std::vector<double>& v) {
    Put<std::uint64_t>(v.size());
    const char* p = reinterpret_cast<const char*>(v.data());
    bytes_.insert(bytes_.end(), p, p + v.size() * sizeof(double));
  }
  const std::vector<char>& bytes() const { return bytes_; }

 private:
  std::vector<char> bytes_;
};

class Reader {
 public:
  Reader(const char* data, std::size_t n) : data_(data), n_(n) {}
  template <typename T>
  bool Get(T* v) {
    if (n_ - pos_ < sizeof(T)) return false;
    std::memcpy(v, data_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  bool GetString(std::string* s) {
    std::uint64_t n = 0;
    if (!Get(&n) || n > n_ - pos_) return false;
    s->assign(data_ + pos_, n);
    pos_ += n;
    return true;
  }
  bool GetDoubles(std::vector<double>* v) {
    std::uint64_t n = 0;
    if (!Get(&n) || n > (n_ - pos_) / sizeof(double)) return false;
    v->resize(n);
    if (n > 0) std::memcpy(v->data(), data_ + pos_, n * sizeof(double));  // data() may be null
    pos_ += n * sizeof(double);
    return true;
  }
  bool AtEnd() const { return pos_ == n_; }

 private:
  const char* data_;
  std::size_t n_;
  std::size_t pos_ = 0;
};

std::vector<char> EncodeCase(const CaseResult& r) {
  Writer w;
  w.Put(r.case_index);
  w.PutDoubles(r.inputs);
  w.Put(r.failed);
  w.PutString(r.reason);
  for (double v : {r.miss_distance_ft, r.t_closest_approach_s, r.final_separation_ft,
                   r.peak_pitch_deg, r.peak_yaw_deg, r.peak_roll_deg, r.t_end_s}) {
    w.Put(v);
  }
  w.PutString(r.termination);
  w.Put(r.points);
  w.PutDoubles(r.trajectory);
  Writer framed;
  framed.Put(kRecordMagic);
  framed.Put<std::uint64_t>(w.bytes().size());
  std::vector<char> out = framed.bytes();
  out.insert(out.end(), w.bytes().begin(), w.bytes().end());
  Writer sum;
  sum.Put(Fnv1a(w.bytes().data(), w.bytes().size()));
  out.insert(out.end(), sum.bytes().begin(), sum.bytes().end());
  return out;
}

bool DecodeCase(const char* data, std::size_t n, CaseResult* r) {
  Reader rd(data, n);
  bool ok = rd.Get(&r->case_index) && rd.GetDoubles(&r->inputs) && rd.Get(&r->failed) &&
            rd.GetString(&r->reason);
  for (double* v : {&r->miss_distance_ft, &r->t_closest_approach_s, &r->final_separation_ft,
                    &r->peak_pitch_deg, &r->peak_yaw_deg, &r->peak_roll_deg, &r->t_end_s}) {
    ok = ok && rd.Get(v);
  }
  ok = ok && rd.GetString(&r->termination) && rd.Get(&r->points) &&
       rd.GetDoubles(&r->trajectory);
  return ok && rd.AtEnd();
}

/// Reads the complete records of one journal file; returns the byte length
/// they cover (a torn or corrupt tail after them is ignored).
std::size_t ReadJournalFile(const std::string& path, std::int64_t case_count,
                            const std::function<void(CaseResult&&)>& take) {
  std::ifstream in(path, std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::size_t pos = 0;
  while (bytes.size() - pos >= 3 * sizeof(std::uint64_t)) {
    std::uint64_t magic = 0, size = 0, sum = 0;
    std::memcpy(&magic, bytes.data() + pos, 8);
    std::memcpy(&size, bytes.data() + pos + 8, 8);
    if (magic != kRecordMagic || size > bytes.size() - pos - 24) break;
    const char* payload = bytes.data() + pos + 16;
    std::memcpy(&sum, payload + size, 8);
    CaseResult r;
    if (sum != Fnv1a(payload, size) || !DecodeCase(payload, size, &r) || r.case_index < 0 ||
        r.case_index >= case_count) {
      break;
    }
    take(std::move(r));
    pos += 24 + size;
  }
  return pos;
}

std::vector<std::string> JournalFiles(const std::string& dir) {
  std::vector<std::string> files;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("rank-", 0) == 0 && e.path().extension() == ".bin") files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  return files;
}

std::string FingerprintText(const Study& study) {
  return fmt::format("{:016x} {}\n", study.fingerprint, study.case_count);
}

}  // namespace

std::string JournalDir(const std::string& output_h5) { return output_h5 + ".journal"; }

void PrepareJournal(const Study& study, const std::string& dir) {
  const std::string path = (std::filesystem::path(dir) / kFingerprintFile).string();
  if (std::filesystem::exists(path)) {
    std::ifstream in(path);
    std::ostringstream text;
    text << in.rdbuf();
    if (text.str() != FingerprintText(study)) {
      throw StudyError({{study.file, 0, "",
                         fmt::format("the journal '{}' belongs to another study (or other base "
                                     "decks); remove it to start afresh",
                                     dir)}});
    }
    return;
  }
  std::filesystem::create_directories(dir);
  std::ofstream out(path, std::ios::binary);
  out << FingerprintText(study);
  if (!out) throw std::runtime_error(fmt::format("sweep journal '{}': cannot write", path));
}

std::vector<bool> ReadJournal(const Study& study, const std::string& dir) {
  std::vector<bool> done(static_cast<std::size_t>(study.case_count), false);
  for (const std::string& file : JournalFiles(dir)) {
    ReadJournalFile(file, study.case_count,
                    [&](CaseResult&& r) { done[static_cast<std::size_t>(r.case_index)] = true; });
  }
  return done;
}

std::vector<std::int64_t> CasesToRun(const std::vector<bool>& done, int rank, int ranks) {
  std::vector<std::int64_t> cases;
  std::int64_t k = 0;
  for (std::size_t i = 0; i < done.size(); ++i) {
    if (done[i]) continue;
    if (k++ % ranks == rank) cases.push_back(static_cast<std::int64_t>(i));
  }
  return cases;
}

std::vector<CaseResult> CollectJournal(const Study& study, const std::string& dir) {
  std::vector<std::optional<CaseResult>> slots(static_cast<std::size_t>(study.case_count));
  for (const std::string& file : JournalFiles(dir)) {
    ReadJournalFile(file, study.case_count, [&](CaseResult&& r) {
      auto& slot = slots[static_cast<std::size_t>(r.case_index)];
      if (!slot) slot = std::move(r);
    });
  }
  std::vector<CaseResult> out;
  out.reserve(slots.size());
  std::int64_t missing = 0;
  for (auto& s : slots) {
    if (s) {
      out.push_back(std::move(*s));
    } else {
      ++missing;
    }
  }
  if (missing > 0) {
    throw std::runtime_error(fmt::format("sweep journal '{}': {} of {} cases have no result", dir,
                                         missing, study.case_count));
  }
  return out;
}

// ---------------------------------------------------------------------------
// The thread pool.

SweepRunSummary RunCases(const Study& study, const AeroFactory& factory,
                         const std::vector<std::int64_t>& cases, const std::string& dir,
                         const SweepOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  SweepRunSummary summary;
  int threads = options.threads > 0 ? options.threads
                                    : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::max(1, std::min<int>(threads, static_cast<int>(std::max<std::size_t>(cases.size(), 1))));
  summary.threads = threads;

  // This rank's journal: drop a torn tail left by a kill, then append.
  const std::string path =
      (std::filesystem::path(dir) / fmt::format("rank-{}.bin", options.rank)).string();
  if (std::filesystem::exists(path)) {
    const std::size_t good = ReadJournalFile(path, study.case_count, [](CaseResult&&) {});
    std::filesystem::resize_file(path, good);
  }
  std::FILE* journal = std::fopen(path.c_str(), "ab");
  if (journal == nullptr) {
    throw std::runtime_error(fmt::format("sweep journal '{}': cannot open for appending", path));
  }
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> closer(journal, std::fclose);

  std::mutex factory_mutex;  // factories need not be thread-safe (HDF5 reads, caches)
  const AeroFactory serialized = [&](const RunConfig& config) {
    const std::lock_guard<std::mutex> lock(factory_mutex);
    return factory(config);
  };
  std::atomic<std::size_t> next{0};
  std::atomic<bool> stop{false};
  std::mutex m;
  std::condition_variable cv;
  std::deque<CaseResult> ready;
  std::exception_ptr error;
  int running = threads;

  const auto worker = [&] {
    try {
      CaseEvaluator evaluator(study, serialized);
      while (!stop.load()) {
        const std::size_t i = next.fetch_add(1);
        if (i >= cases.size()) break;
        CaseResult r = evaluator.Evaluate(cases[i]);
        if (!KeepsTrajectory(study, r)) {
          r.trajectory.clear();
          r.trajectory.shrink_to_fit();
        }
        const std::lock_guard<std::mutex> lock(m);
        ready.push_back(std::move(r));
        cv.notify_one();
      }
    } catch (...) {
      const std::lock_guard<std::mutex> lock(m);
      if (!error) error = std::current_exception();
      stop.store(true);
    }
    const std::lock_guard<std::mutex> lock(m);
    --running;
    cv.notify_one();
  };
  std::vector<std::jthread> pool;
  for (int i = 0; i < threads; ++i) pool.emplace_back(worker);

  SweepProgress progress;
  progress.total = static_cast<std::int64_t>(cases.size());
  std::string write_error;
  while (true) {
    std::deque<CaseResult> batch;
    {
      std::unique_lock<std::mutex> lock(m);
      cv.wait(lock, [&] { return !ready.empty() || running == 0; });
      batch.swap(ready);
      if (batch.empty() && running == 0) break;
    }
    for (const CaseResult& r : batch) {
      const std::vector<char> bytes = EncodeCase(r);
      if (std::fwrite(bytes.data(), 1, bytes.size(), journal) != bytes.size() ||
          std::fflush(journal) != 0) {
        write_error = fmt::format("sweep journal '{}': write failed", path);
        stop.store(true);
        break;
      }
      ++progress.done;
      if (!r.safe()) ++progress.unsafe;
      progress.elapsed_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      progress.remaining_s = progress.elapsed_s / static_cast<double>(progress.done) *
                             static_cast<double>(progress.total - progress.done);
      if (options.progress) options.progress(progress);
    }
  }
  pool.clear();  // joins
  if (error) std::rethrow_exception(error);
  if (!write_error.empty()) throw std::runtime_error(write_error);
  summary.run = progress.done;
  summary.unsafe = progress.unsafe;
  summary.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

SweepRunSummary RunSweep(const Study& study, const AeroFactory& factory,
                         const std::string& output_h5, const SweepOptions& options) {
  const std::string dir = JournalDir(output_h5);
  PrepareJournal(study, dir);
  const std::vector<std::int64_t> cases = CasesToRun(ReadJournal(study, dir), 0, 1);
  SweepOptions one = options;
  one.rank = 0;
  const SweepRunSummary summary = RunCases(study, factory, cases, dir, one);
  std::unique_ptr<AeroSource> source = factory(study.base.config);
  WriteSweepFile(study, dir, output_h5, source->Describe());
  return summary;
}

}  // namespace storesep::sweep
