// feedrig firmware port: the drive's parameter storage (see param_store.hpp).
#include "param_store.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <utility>
#include <vector>

namespace feedrig::port {

namespace {

std::string trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const size_t e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::string full(double v) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string where(const std::string& source, int line) {
  return source + ":" + std::to_string(line) + ": ";
}

// fsync of the folder holding `path`, so that the rename itself is durable.
void sync_folder(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd >= 0) {
    (void)::fsync(fd);
    ::close(fd);
  }
}

}  // namespace

fr_params_t default_params(double tick_s) {
  fr_params_t p;
  fr_params_defaults(&p);
  p.tick_s = tick_s;
  return p;
}

fr_params_t parse_param_file(const std::string& text, const std::string& source) {
  fr_params_t p;
  fr_params_defaults(&p);
  std::vector<std::pair<std::string, double>> values;
  std::vector<int> lines;
  bool have_format = false, have_version = false;
  std::istringstream in(text);
  std::string raw;
  int line = 0;
  while (std::getline(in, raw)) {
    ++line;
    const size_t hash = raw.find('#');
    const std::string s = trim(hash == std::string::npos ? raw : raw.substr(0, hash));
    if (s.empty()) continue;
    const size_t eq = s.find('=');
    if (eq == std::string::npos) {
      throw ParamFileError(where(source, line) + "expected `name = value` (got '" + s + "')");
    }
    const std::string name = trim(s.substr(0, eq));
    const std::string value = trim(s.substr(eq + 1));
    if (name.empty() || value.empty()) {
      throw ParamFileError(where(source, line) + "expected `name = value` (got '" + s + "')");
    }
    if (name == "format") {
      if (value != kParamFileFormat) {
        throw ParamFileError(where(source, line) + "format: must be " + kParamFileFormat + " (got '" + value + "')");
      }
      have_format = true;
      continue;
    }
    if (name == "version") {
      if (value != std::to_string(kParamFileVersion)) {
        throw ParamFileError(where(source, line) + "version: must be " + std::to_string(kParamFileVersion) +
                             " (got '" + value + "')");
      }
      have_version = true;
      continue;
    }
    const fr_param_desc_t* d = fr_param_by_name(name.c_str());
    if (d == nullptr) {
      std::string known;
      const fr_param_desc_t* t = fr_param_table();
      for (int i = 0; i < FR_PARAM_COUNT; ++i) known += (i ? ", " : "") + std::string(t[i].name);
      throw ParamFileError(where(source, line) + name + ": unknown parameter (the drive's are " + known + ")");
    }
    for (size_t i = 0; i < values.size(); ++i) {
      if (values[i].first == name) {
        throw ParamFileError(where(source, line) + name + ": given twice (first on line " +
                             std::to_string(lines[i]) + ")");
      }
    }
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(value.c_str(), &end);
    if (end == value.c_str() || *end != '\0' || (errno == ERANGE && std::isinf(v))) {
      throw ParamFileError(where(source, line) + name + ": not a number: '" + value + "' (allowed " +
                           describe_range(*d) + (d->type == FR_PT_U32 ? ", integer" : "") + " " + d->unit + ")");
    }
    const Refusal r = DriveService::merge(p, {{name, v}});
    if (!r.ok() && r.code != FR_E_INCONSISTENT) throw ParamFileError(where(source, line) + r.reason);
    fr_param_put(&p, d, v);
    values.emplace_back(name, v);
    lines.push_back(line);
  }
  if (!have_format) {
    throw ParamFileError(source + ": format: missing (the first setting must be `format = " +
                         std::string(kParamFileFormat) + "`)");
  }
  if (!have_version) {
    throw ParamFileError(source + ": version: missing (`version = " + std::to_string(kParamFileVersion) + "`)");
  }
  // the values together (travel window, integration times against their loop periods)
  const Refusal r = DriveService::merge(p, {});
  if (!r.ok()) {
    int at = 0;
    for (size_t i = 0; i < values.size(); ++i) {
      if (values[i].first == r.param) at = lines[i];
    }
    throw ParamFileError((at ? where(source, at) : source + ": ") + r.reason);
  }
  return p;
}

fr_params_t load_param_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw ParamFileError(path + ": cannot read the drive parameter file (" + std::strerror(errno) + ")");
  std::ostringstream ss;
  ss << f.rdbuf();
  if (f.bad()) throw ParamFileError(path + ": cannot read the drive parameter file");
  return parse_param_file(ss.str(), path);
}

std::string format_param_file(const fr_params_t& p, const std::string& comment) {
  std::string out =
      "# feedrig drive parameters: the drive's stored parameter set (docs/drive-params.md).\n";
  std::istringstream c(comment);
  std::string line;
  while (std::getline(c, line)) out += "# " + line + "\n";
  out += "# One `name = value` a line, names and ranges of the firmware's parameter table;\n"
         "# a parameter left out keeps its firmware default.\n";
  out += std::string("format = ") + kParamFileFormat + "\n";
  out += "version = " + std::to_string(kParamFileVersion) + "\n";
  const fr_param_desc_t* t = fr_param_table();
  for (int i = 0; i < FR_PARAM_COUNT; ++i) {
    std::string l = std::string(t[i].name) + " = " + full(fr_param_get(&p, &t[i]));
    if (l.size() < 36) l.append(36 - l.size(), ' ');
    l += std::string("  # [") + t[i].unit + "] " + describe_range(t[i]) + "\n";
    out += l;
  }
  return out;
}

Refusal store_param_file(const std::string& path, const fr_params_t& p, const std::string& comment) {
  auto fail = [&](const std::string& what, int err) {
    Refusal r;
    r.code = FR_E_STATE;
    r.param = "store";
    r.reason = "store: " + what + " " + path + " (" + std::strerror(err) + "); the stored parameters are unchanged";
    return r;
  };
  fr_params_t check = p;
  const Refusal bad = DriveService::merge(check, {});
  if (!bad.ok()) return bad;  // never store a set the drive would refuse at boot
  const std::string text = format_param_file(p, comment);
  const std::string tmp = path + ".tmp." + std::to_string(static_cast<long>(::getpid()));
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return fail("cannot create a temporary file beside", errno);
  size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : EIO;
      ::close(fd);
      ::unlink(tmp.c_str());
      return fail("cannot write a temporary file beside", err);
    }
    done += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    return fail("cannot flush a temporary file beside", err);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    return fail("cannot replace", err);
  }
  sync_folder(path);
  return {};
}

fr_params_t ParamStorage::boot(bool* stored) const {
  if (stored) *stored = false;
  fr_params_t p;
  fr_params_defaults(&p);
  if (path_.empty()) return p;
  if (::access(path_.c_str(), F_OK) != 0 && errno == ENOENT) return p;
  p = load_param_file(path_);
  if (stored) *stored = true;
  return p;
}

Refusal ParamStorage::store(const fr_params_t& p) const {
  if (path_.empty()) {
    Refusal r;
    r.code = FR_E_STATE;
    r.param = "store";
    r.reason = "store: this drive has no parameter storage (start it with --params FILE)";
    return r;
  }
  return store_param_file(path_, p, "stored by the drive on request (STORE_PARAMS / CiA 301 0x1010 \"save\")");
}

Refusal ParamStorage::restore_defaults(double tick_s) const {
  if (path_.empty()) {
    Refusal r;
    r.code = FR_E_STATE;
    r.param = "restore";
    r.reason = "restore: this drive has no parameter storage (start it with --params FILE)";
    return r;
  }
  Refusal r = store_param_file(path_, default_params(tick_s),
                               "the firmware defaults, restored on request (RESTORE_DEFAULTS / CiA 301 0x1011 "
                               "\"load\"); they apply when the drive restarts");
  if (!r.ok()) {
    r.param = "restore";
    r.reason = "restore" + r.reason.substr(5);
  }
  return r;
}

}  // namespace feedrig::port
