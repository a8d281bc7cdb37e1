// Typed exception hierarchy of pvm. Every message names the file / key / line, the value, and the fix.
#pragma once
#include <stdexcept>
#include <string>

namespace pvm {

// Base of every error pvm reports to a user. what() is a single line: cause and fix.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& msg) : std::runtime_error(msg) {}
};

// A model spec is malformed, has an unknown key, a wrong type or an impossible value.
class SpecError : public Error {
 public:
  using Error::Error;
};

// A data path is missing or unreadable, a video has no frames, a camera is absent, labels mismatch.
class DataError : public Error {
 public:
  using Error::Error;
};

// A snapshot cannot be written or read (corrupt, truncated, wrong version, wrong model).
class SnapshotError : public Error {
 public:
  using Error::Error;
};

// A NaN or Inf appeared in the network state; the message names the unit and the step.
class NumericError : public Error {
 public:
  using Error::Error;
};

// A command-line usage problem (bad flag combination, unwritable output folder).
class UsageError : public Error {
 public:
  using Error::Error;
};

// A run stopped by SIGINT or SIGTERM before it finished (StopSignals): the command exits with 128 + the
// signal (130, 143) after its outputs are cleaned up.
class Interrupted : public Error {
 public:
  Interrupted(int signal, const std::string& msg) : Error(msg), signal_(signal) {}
  int signal() const { return signal_; }

 private:
  int signal_;
};

// A spec option that pvm accepts but does not implement yet.
class UnsupportedError : public SpecError {
 public:
  using SpecError::SpecError;
};

}  // namespace pvm
