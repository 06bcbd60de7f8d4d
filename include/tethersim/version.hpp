#pragma once
/// @file version.hpp
/// What built this tethersim: the release and the git commit.

namespace tethersim {

/// The release version of the project, e.g. "0.1.0" (CMake's project version).
const char* release_version();

/// The release and the commit that built it, e.g. "0.1.0+git.1a2b3c4d5e6f",
/// "-dirty" appended when tracked files differed from the commit, or
/// "0.1.0 (no git)" for a build from a source archive. Shown by --version
/// and stored as every HDF5 file's `tethersim_version`.
const char* version();

}  // namespace tethersim
