// The sweep journal (journal.hpp): per-rank append-only files of checksummed
// case records. The layout is specified in docs/sweep.md ("Journal and resume").
#include "storesep/sweep/journal.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <optional>
#include <sstream>
#include <stdexcept>

namespace storesep::sweep {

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

JournalWriter::JournalWriter(const Study& study, const std::string& dir, int rank)
    : path_((std::filesystem::path(dir) / fmt::format("rank-{}.bin", rank)).string()),
      file_(nullptr, std::fclose) {
  // Drop a torn tail left by a kill, then append.
  if (std::filesystem::exists(path_)) {
    const std::size_t good = ReadJournalFile(path_, study.case_count, [](CaseResult&&) {});
    std::filesystem::resize_file(path_, good);
  }
  file_.reset(std::fopen(path_.c_str(), "ab"));
  if (file_ == nullptr) {
    throw std::runtime_error(fmt::format("sweep journal '{}': cannot open for appending", path_));
  }
}

bool JournalWriter::Append(const CaseResult& result) {
  const std::vector<char> bytes = EncodeCase(result);
  return std::fwrite(bytes.data(), 1, bytes.size(), file_.get()) == bytes.size() &&
         std::fflush(file_.get()) == 0;
}

}  // namespace storesep::sweep
