// feedrig firmware port (Linux, C++): the drive's parameter storage, its
// non-volatile memory as a file. A drive starts from what it stored (or from
// the firmware defaults when nothing is stored), takes new parameters over its
// link, and stores them, or the defaults, on request (CiA 301 0x1010 "save" /
// 0x1011 "load" over CAN, STORE_PARAMS / RESTORE_DEFAULTS over LCM).
//
// The file ("feedrig-drive-params" version 1; docs/drive-params.md) is plain text:
//
//   # comments start with '#', blank lines are ignored
//   format = feedrig-drive-params
//   version = 1
//   kp = 208.333          # one `name = value` a line; names of fr_param_table()
//   i_limit_a = inf       # decimal numbers; inf / -inf where the table allows them
//
// Every name is a parameter of the firmware's table (fr_param_table(): the file
// follows the table as it grows, nothing here lists parameters by hand); one the
// file leaves out keeps its firmware default. A file that does not parse or holds
// a value out of range is refused as a whole with the file, line, parameter and
// allowed range named. Written atomically (a temporary file, then rename), with
// every parameter at full precision (%.17g: a double reads back bit for bit).
#pragma once

#include <stdexcept>
#include <string>
#include <utility>

#include "drive_service.hpp"
#include "feedrig/fr_axis.h"

namespace feedrig::port {

inline constexpr const char* kParamFileFormat = "feedrig-drive-params";
inline constexpr int kParamFileVersion = 1;

// A parameter file that cannot be read or is refused: what() is one line,
// "FILE:LINE: NAME: reason (allowed RANGE UNIT, got VALUE)" or "FILE: reason".
class ParamFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The firmware defaults at a drive's tick period (the tick is the drive's own,
// fixed for its life: restoring defaults keeps it).
fr_params_t default_params(double tick_s);

// Parses a parameter file's text over the firmware defaults. `source` names it in errors.
fr_params_t parse_param_file(const std::string& text, const std::string& source);
// Reads and parses a file (ParamFileError when it cannot be read or is refused).
fr_params_t load_param_file(const std::string& path);
// The file's text for a parameter set; `comment` (may be empty, may span lines) goes
// into the header as comment lines.
std::string format_param_file(const fr_params_t& p, const std::string& comment);
// Writes the set atomically (PATH.tmp.PID, fsync, rename, fsync of the folder).
// A refusal (FR_E_STATE, param "store") says why it could not; the old file stays then.
Refusal store_param_file(const std::string& path, const fr_params_t& p, const std::string& comment);

// A drive's storage: a file path, or none ("" : the drive runs on the firmware
// defaults and refuses to store).
class ParamStorage {
 public:
  ParamStorage() = default;
  explicit ParamStorage(std::string path) : path_(std::move(path)) {}
  bool present() const { return !path_.empty(); }
  const std::string& path() const { return path_; }
  // What the drive boots with: the stored set when the file exists, else the
  // firmware defaults; `stored` (may be null) says which.
  // ParamFileError when the file exists but cannot be read or is refused.
  fr_params_t boot(bool* stored) const;
  // Store a set (the parameters the drive runs with), or the defaults at tick_s.
  Refusal store(const fr_params_t& p) const;
  Refusal restore_defaults(double tick_s) const;

 private:
  std::string path_;
};

}  // namespace feedrig::port
