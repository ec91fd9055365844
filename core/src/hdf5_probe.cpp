#include "storesep/core/hdf5_probe.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <hdf5.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <climits>
#include <csignal>
#include <cstring>
#include <mutex>
#include <set>
#include <string>
#include <system_error>
#include <tuple>
#include <vector>

#include "storesep/core/hdf5_util.hpp"

// A sanitizer build's death callback is libFuzzer's, which would write the
// child's crash as a finding of its own; the child clears it (absent in
// ordinary builds: the weak symbol is then null).
extern "C" void __sanitizer_set_death_callback(void (*callback)()) __attribute__((weak));

namespace storesep::core::hdf5 {
namespace {

/// What the walk returns on success: the file walked, or not one HDF5 opens
/// (the reader's own open then refuses it with HDF5's reason).
constexpr const char* kWalked = "ok";

/// HDF5 left an error: its detail, else `what`.
std::string Failure(const char* what) {
  const std::string detail = TakeHdf5ErrorDetail();
  return detail.empty() ? what : detail;
}

/// Reads `count` elements of `object`'s value (an attribute or a dataset) in
/// the native form of its type, which makes HDF5 follow variable-length data
/// into the global heap; true on success.
bool ReadValue(hid_t object, hid_t file_type, hid_t space, bool is_attribute) {
  const hssize_t count = H5Sget_simple_extent_npoints(space);
  const Handle memory(H5Tget_native_type(file_type, H5T_DIR_ASCEND), H5Tclose);
  if (count < 0 || memory.get() < 0) return false;
  const std::size_t element = H5Tget_size(memory.get());
  // Larger than any reader reads (kMaxReadBytes): the reader refuses it.
  if (element == 0 || static_cast<std::uint64_t>(count) > kMaxReadBytes / element) return true;
  std::vector<unsigned char> buffer(static_cast<std::size_t>(count) * element);
  const herr_t read = is_attribute ? H5Aread(object, memory.get(), buffer.data())
                                   : H5Dread(object, memory.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT,
                                             buffer.data());
  if (read < 0) return false;
  const bool variable = H5Tdetect_class(memory.get(), H5T_VLEN) > 0 ||
                        H5Tis_variable_str(memory.get()) > 0;
  return !variable || H5Dvlen_reclaim(memory.get(), space, H5P_DEFAULT, buffer.data()) >= 0;
}

herr_t WalkAttribute(hid_t object, const char* name, const H5A_info_t*, void*) {
  const Handle attribute(H5Aopen(object, name, H5P_DEFAULT), H5Aclose);
  if (attribute.get() < 0) return -1;
  const Handle type(H5Aget_type(attribute.get()), H5Tclose);
  const Handle space(H5Aget_space(attribute.get()), H5Sclose);
  if (type.get() < 0 || space.get() < 0) return -1;
  return ReadValue(attribute.get(), type.get(), space.get(), true) ? 0 : -1;
}

herr_t SkipLink(hid_t, const char*, const H5L_info_t*, void*) { return 0; }

/// Whether `object`'s creation properties track creation order for links
/// (groups) or attributes: then that second index is walked too.
bool TracksOrder(hid_t plist, bool links) {
  unsigned flags = 0;
  const herr_t got = links ? H5Pget_link_creation_order(plist, &flags)
                           : H5Pget_attr_creation_order(plist, &flags);
  return got >= 0 && (flags & H5P_CRT_ORDER_TRACKED) != 0;
}

/// The creation properties of a group, dataset or named datatype.
hid_t CreationProperties(hid_t object, H5O_type_t type) {
  if (type == H5O_TYPE_GROUP) return H5Gget_create_plist(object);
  if (type == H5O_TYPE_DATASET) return H5Dget_create_plist(object);
  return H5Tget_create_plist(object);
}

/// Every attribute of `object` by name and, where tracked, by creation order.
bool WalkAttributes(hid_t object, H5O_type_t type) {
  const Handle plist(CreationProperties(object, type), H5Pclose);
  if (plist.get() < 0) return false;
  hsize_t position = 0;
  if (H5Aiterate2(object, H5_INDEX_NAME, H5_ITER_NATIVE, &position, WalkAttribute, nullptr) < 0)
    return false;
  position = 0;
  return !TracksOrder(plist.get(), false) ||
         H5Aiterate2(object, H5_INDEX_CRT_ORDER, H5_ITER_NATIVE, &position, WalkAttribute,
                     nullptr) >= 0;
}

/// A group's creation-order index of links, where tracked (the name index is
/// the one H5Ovisit follows).
bool WalkGroup(hid_t group) {
  const Handle plist(H5Gget_create_plist(group), H5Pclose);
  if (plist.get() < 0) return false;
  hsize_t position = 0;
  return !TracksOrder(plist.get(), true) ||
         H5Literate(group, H5_INDEX_CRT_ORDER, H5_ITER_NATIVE, &position, SkipLink, nullptr) >= 0;
}

/// A dataset's type, shape, creation properties and chunk index (its storage
/// size walks the index); the data itself where variable-length.
bool WalkDataset(hid_t dataset) {
  const Handle type(H5Dget_type(dataset), H5Tclose);
  const Handle space(H5Dget_space(dataset), H5Sclose);
  const Handle plist(H5Dget_create_plist(dataset), H5Pclose);
  if (type.get() < 0 || space.get() < 0 || plist.get() < 0) return false;
  H5Eclear2(H5E_DEFAULT);
  (void)H5Dget_storage_size(dataset);  // 0 on failure too: the error stack tells
  if (H5Eget_num(H5E_DEFAULT) > 0) return false;
  const bool variable =
      H5Tdetect_class(type.get(), H5T_VLEN) > 0 || H5Tis_variable_str(type.get()) > 0;
  return !variable || ReadValue(dataset, type.get(), space.get(), false);
}

herr_t WalkObject(hid_t root, const char* name, const H5O_info_t* info, void*) {
  const Handle object(H5Oopen(root, name, H5P_DEFAULT), H5Oclose);
  if (object.get() < 0 || !WalkAttributes(object.get(), info->type)) return -1;
  if (info->type == H5O_TYPE_GROUP) return WalkGroup(object.get()) ? 0 : -1;
  if (info->type == H5O_TYPE_DATASET) return WalkDataset(object.get()) ? 0 : -1;
  return 0;
}

/// Opens as the readers do: read-only, else as a SWMR read with one read of
/// each piece of metadata (a killed writer's record; core/src/record.cpp).
hid_t OpenAsTheReadersDo(const std::string& path) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (file >= 0) return file;
  H5Eclear2(H5E_DEFAULT);
  const Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  if (fapl.get() < 0 || H5Pset_metadata_read_attempts(fapl.get(), 1) < 0) return -1;
  return H5Fopen(path.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, fapl.get());
}

/// The child's answer: kWalked, or HDF5's detail of what failed.
std::string Walk(const std::string& path) {
  const QuietHdf5Errors quiet;
  if (H5Fis_hdf5(path.c_str()) <= 0) return kWalked;
  const Handle file(OpenAsTheReadersDo(path), H5Fclose);
  if (file.get() < 0) return kWalked;
  if (H5Ovisit2(file.get(), H5_INDEX_NAME, H5_ITER_NATIVE, WalkObject, nullptr, H5O_INFO_ALL) < 0)
    return Failure("walking the file's objects");
  return kWalked;
}

/// The child's crash ends it quietly: no core file, no message on the
/// user's terminal, no sanitizer or fuzzer handler of the parent's.
void QuietCrashes() {
  const rlimit no_core{0, 0};
  setrlimit(RLIMIT_CORE, &no_core);
  for (int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT, SIGTRAP}) std::signal(sig, SIG_DFL);
  if (__sanitizer_set_death_callback != nullptr) __sanitizer_set_death_callback(nullptr);
  const int null = open("/dev/null", O_WRONLY);
  if (null >= 0) dup2(null, STDERR_FILENO);
}

[[noreturn]] void RunChild(const std::string& path, int out) {
  QuietCrashes();
  std::string answer;
  try {
    answer = Walk(path);
  } catch (const std::exception& e) {
    answer = e.what();
  }
  for (std::size_t sent = 0; sent < answer.size();) {
    const ssize_t n = write(out, answer.data() + sent, answer.size() - sent);
    if (n <= 0) break;
    sent += static_cast<std::size_t>(n);
  }
  _exit(0);
}

/// The child's answer, or nothing if it has not finished within `limit_s`
/// (it is then killed: a walk that libhdf5 never ends is bounded work too).
std::optional<std::string> ReadAnswer(int in, pid_t child, double limit_s) {
  using Clock = std::chrono::steady_clock;
  const Clock::time_point deadline =
      Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(limit_s));
  std::string text;
  char chunk[512];
  for (;;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
    if (left <= 0) {
      kill(child, SIGKILL);
      return std::nullopt;
    }
    pollfd ready{in, POLLIN, 0};
    const int n_ready = poll(&ready, 1, static_cast<int>(std::min<long long>(left, INT_MAX)));
    if (n_ready < 0 && errno != EINTR) throw std::system_error(errno, std::generic_category(), "poll");
    if (n_ready <= 0) continue;
    const ssize_t n = read(in, chunk, sizeof chunk);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return text;
    text.append(chunk, static_cast<std::size_t>(n));
  }
}

int WaitFor(pid_t child) {
  int status = 0;
  while (waitpid(child, &status, 0) < 0) {
    if (errno != EINTR) throw std::system_error(errno, std::generic_category(), "waitpid");
  }
  return status;
}

std::optional<std::string> Verdict(int status, const std::string& answer) {
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    return "damaged HDF5 file (the HDF5 library failed reading it: signal " + std::to_string(sig) +
           ", " + strsignal(sig) + ")";
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    return "damaged HDF5 file (the HDF5 library failed reading it: exit status " +
           std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ")";
  }
  if (answer == kWalked) return std::nullopt;
  return "damaged HDF5 file (HDF5 says: " + answer + ")";
}

/// A file as the walk saw it: device, inode, size and change times (ns).
using FileVersion = std::tuple<dev_t, ino_t, off_t, long long, long long>;

std::optional<FileVersion> VersionOf(const std::string& path) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) return std::nullopt;
  return FileVersion{st.st_dev, st.st_ino, st.st_size,
                     st.st_mtim.tv_sec * 1000000000LL + st.st_mtim.tv_nsec,
                     st.st_ctim.tv_sec * 1000000000LL + st.st_ctim.tv_nsec};
}

/// The file versions that walked clean in this process: a sweep's cases
/// open the same grid and model files again and again.
class CleanWalks {
 public:
  bool Contains(const FileVersion& v) {
    const std::lock_guard<std::mutex> lock(mutex_);
    return clean_.count(v) > 0;
  }
  void Add(const FileVersion& v) {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (clean_.size() < kMaxRemembered) clean_.insert(v);
  }

 private:
  static constexpr std::size_t kMaxRemembered = 4096;
  std::mutex mutex_;
  std::set<FileVersion> clean_;
};

CleanWalks& Remembered() {
  static CleanWalks walks;
  return walks;
}

std::optional<std::string> Walked(const std::string& path, double limit_s) {
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) throw std::system_error(errno, std::generic_category(), "pipe");
  const pid_t child = fork();
  if (child < 0) {
    const int error = errno;
    close(fds[0]);
    close(fds[1]);
    throw std::system_error(error, std::generic_category(), "fork");
  }
  if (child == 0) {
    close(fds[0]);
    RunChild(path, fds[1]);
  }
  close(fds[1]);
  const std::optional<std::string> answer = ReadAnswer(fds[0], child, limit_s);
  close(fds[0]);
  const int status = WaitFor(child);
  if (!answer) {
    return fmt::format("damaged HDF5 file (the HDF5 library did not finish walking it in {:.6g} s)",
                       limit_s);
  }
  return Verdict(status, *answer);
}

}  // namespace

std::optional<std::string> Hdf5StructureProblem(const std::string& path, double limit_s) {
  const std::optional<FileVersion> version = VersionOf(path);
  if (version && Remembered().Contains(*version)) return std::nullopt;
  std::optional<std::string> problem = Walked(path, limit_s);
  if (!problem && version && VersionOf(path) == version) Remembered().Add(*version);
  return problem;
}

}  // namespace storesep::core::hdf5
