#pragma once
// libhdf5 (1.10.8 on Debian 12) can crash on a damaged file even where its
// checksums catch the damage: a failed dense-group iteration frees a link
// table it never filled (HDFGroup/hdf5 #5375, fixed upstream in 2025, PR
// #5936), and files of the older, unchecksummed format reach more such paths
// (docs/hardening.md "A damaged file and libhdf5"). So every reader first
// has the file's structure walked by libhdf5 in a forked child: a crash
// there is a refusal of the file, not of storesep.
#include <optional>
#include <string>

namespace storesep::core::hdf5 {

/// What stops libhdf5 reading `path` safely, or nothing: the file is opened
/// in a child process (read-only, and as a SWMR read for a killed writer's
/// record) and every object header, link, attribute (its value too) and
/// chunk index HDF5 reaches from the root is walked; variable-length data
/// (global heap) is read too. The answer is "damaged HDF5 file (the HDF5
/// library failed reading it: ...)" for a crash or "damaged HDF5 file (HDF5
/// says: ...)" for an error. Each reader throws its own error with it,
/// naming the file. storesep calls HDF5 from one thread at a time, so the
/// child never inherits HDF5's lock held by another thread. A walk that has
/// not finished in `limit_s` is killed and the file named damaged (the
/// default: a 10-MB sweep result walks in about 0.1 s). A file that walked
/// clean is remembered by device, inode, size and change times for the rest
/// of the process, and not walked again (a sweep's cases reopen theirs).
inline constexpr double kWalkLimitS = 60.0;
std::optional<std::string> Hdf5StructureProblem(const std::string& path,
                                                double limit_s = kWalkLimitS);

}  // namespace storesep::core::hdf5
