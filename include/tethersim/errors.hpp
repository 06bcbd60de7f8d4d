#pragma once
/// @file errors.hpp
/// The two failure classes of the command line: bad input (exit 2) and a run
/// that could not be completed (solver or I/O, exit 1).
#include <stdexcept>
#include <string>

namespace tethersim {

/// A case file, an override or a flag is invalid. The message names the file,
/// the key and what was expected. Maps to exit code 2.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The solver or the file system failed during a run. Maps to exit code 1.
class RunError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A RunError whose message already says where the run stood (simulated
/// time, last step, IDA's counters); other failures get that added.
class LocatedRunError : public RunError {
 public:
  using RunError::RunError;
};

/// The step budget or the wall-time limit was exceeded.
class BudgetError : public LocatedRunError {
 public:
  using LocatedRunError::LocatedRunError;
};

/// The run was cancelled (SIGINT, SIGTERM, SIGHUP).
class InterruptedError : public LocatedRunError {
 public:
  using LocatedRunError::LocatedRunError;
};

}  // namespace tethersim
