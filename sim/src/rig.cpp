#include "feedrig/sim/rig.hpp"

#include <dlfcn.h>

#include <algorithm>
#include <cstdlib>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include <toml++/toml.h>

#include "feedrig/sim/modal_io.hpp"

namespace feedrig::sim {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

std::string fmt(double v) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  std::ostringstream s;
  s << v;
  return s.str();
}

std::string join(const std::string& prefix, const std::string& k) {
  return prefix.empty() ? k : prefix + "." + k;
}

// Reads one table; remembers which keys were consumed so that the rest can be
// reported as unknown.
class Reader {
 public:
  Reader(const toml::table* t, std::string prefix) : t_(t), prefix_(std::move(prefix)) {}

  std::string key(const std::string& k) const { return join(prefix_, k); }
  bool has(const std::string& k) const { return t_ && t_->get(k); }

  const toml::node* get(const std::string& k, bool required) {
    seen_.insert(k);
    const toml::node* n = t_ ? t_->get(k) : nullptr;
    if (!n && required) throw RigError(key(k), "missing required value");
    return n;
  }

  // A number in [lo, hi] (the ends included unless open_lo/open_hi).
  void real(const std::string& k, double& dst, bool required, double lo, double hi,
            bool open_lo = false, bool open_hi = false) {
    const toml::node* n = get(k, required);
    if (!n) return;
    double v;
    if (auto f = n->as_floating_point()) {
      v = f->get();
    } else if (auto i = n->as_integer()) {
      v = static_cast<double>(i->get());
    } else {
      throw RigError(key(k), std::string("wrong type: must be a number, is ") + type_name(*n));
    }
    const bool ok = !std::isnan(v) && (open_lo ? v > lo : v >= lo) && (open_hi ? v < hi : v <= hi);
    if (!ok) {
      throw RigError(key(k), "out of range: " + fmt(v) + " not in " + (open_lo ? "(" : "[") +
                                 fmt(lo) + ", " + fmt(hi) + (open_hi ? ")" : "]"));
    }
    dst = v;
  }

  void integer(const std::string& k, std::int64_t& dst, bool required, std::int64_t lo,
               std::int64_t hi) {
    const toml::node* n = get(k, required);
    if (!n) return;
    auto i = n->as_integer();
    if (!i) throw RigError(key(k), std::string("wrong type: must be an integer, is ") + type_name(*n));
    const std::int64_t v = i->get();
    if (v < lo || v > hi) {
      throw RigError(key(k), "out of range: " + std::to_string(v) + " not in [" + std::to_string(lo) +
                                 ", " + std::to_string(hi) + "]");
    }
    dst = v;
  }

  void string(const std::string& k, std::string& dst, bool required) {
    const toml::node* n = get(k, required);
    if (!n) return;
    auto s = n->as_string();
    if (!s) throw RigError(key(k), std::string("wrong type: must be a string, is ") + type_name(*n));
    dst = s->get();
  }

  const toml::table* table(const std::string& k, bool required) {
    const toml::node* n = get(k, required);
    if (!n) return nullptr;
    auto t = n->as_table();
    if (!t) throw RigError(key(k), std::string("wrong type: must be a table, is ") + type_name(*n));
    return t;
  }

  void reject_unknown() const {
    if (!t_) return;
    for (const auto& [k, v] : *t_) {
      (void)v;
      const std::string s(k.str());
      if (!seen_.count(s)) throw RigError(key(s), "unknown key");
    }
  }

  static const char* type_name(const toml::node& n) {
    switch (n.type()) {
      case toml::node_type::table: return "a table";
      case toml::node_type::array: return "an array";
      case toml::node_type::string: return "a string";
      case toml::node_type::integer: return "an integer";
      case toml::node_type::floating_point: return "a float";
      case toml::node_type::boolean: return "a boolean";
      case toml::node_type::date: return "a date";
      case toml::node_type::time: return "a time";
      case toml::node_type::date_time: return "a date-time";
      default: return "nothing";
    }
  }

 private:
  const toml::table* t_;
  std::string prefix_;
  std::set<std::string> seen_;
};

void parse_drive(const toml::table* t, Rig& rig) {
  if (!t) return;
  std::vector<std::pair<const toml::node*, std::string>> items;
  for (const auto& [k, v] : *t) items.emplace_back(&v, std::string(k.str()));
  std::stable_sort(items.begin(), items.end(), [](const auto& a, const auto& b) {
    const auto& sa = a.first->source().begin;
    const auto& sb = b.first->source().begin;
    return sa.line != sb.line ? sa.line < sb.line : sa.column < sb.column;
  });
  for (const auto& [n, k] : items) {
    double v;
    if (auto f = n->as_floating_point()) {
      v = f->get();
    } else if (auto i = n->as_integer()) {
      v = static_cast<double>(i->get());
    } else if (auto b = n->as_boolean()) {
      v = b->get() ? 1.0 : 0.0;
    } else {
      throw RigError("drive." + k, std::string("wrong type: must be a number or a boolean, is ") +
                                       Reader::type_name(*n));
    }
    if (std::isnan(v)) throw RigError("drive." + k, "out of range: nan is not allowed");
    rig.drive.emplace_back(k, v);
  }
}

void parse_mechanics(const toml::table* t, const std::string& base_dir, Rig& rig) {
  Reader r(t, "mechanics");
  std::string model;
  r.string("model", model, true);
  if (model == "rigid") {
    rig.mechanics_kind = MechanicsKind::kRigid;
    r.real("mass_kg", rig.rigid_mass_kg, true, 0.0, 1e5, true, false);
    r.reject_unknown();
  } else if (model == "flexible") {
    rig.mechanics_kind = MechanicsKind::kFlexible;
    toml::table rest = *t;
    rest.erase("model");
    if (const toml::table* p = rest["payload"].as_table(); p && p->contains("mass_kg")) {
      throw RigError("mechanics.payload.mass_kg",
                     "set the payload mass in [payload] mass_kg (x_m may stay here)");
    }
    rig.flexible = parse_flexible_mechanics(rest, "mechanics");
  } else if (model == "modal_file") {
    rig.mechanics_kind = MechanicsKind::kModalFile;
    std::string p;
    r.string("path", p, true);
    r.reject_unknown();
    std::filesystem::path fp(p);
    if (fp.is_relative()) fp = std::filesystem::path(base_dir) / fp;
    rig.modal_file = fp.lexically_normal().string();
    if (!std::filesystem::exists(rig.modal_file)) {
      throw RigError("mechanics.path", "no such modal file: " + rig.modal_file);
    }
    try {
      rig.modal_file_model = read_modal_file(rig.modal_file);
    } catch (const RigError& e) {
      throw RigError("mechanics.path", rig.modal_file + ": " + e.what());
    }
  } else {
    throw RigError("mechanics.model",
                   "out of range: \"" + model + "\" not one of \"rigid\", \"flexible\", \"modal_file\"");
  }
}

}  // namespace

Rig parse_rig(const std::string& text, const std::string& base_dir, const std::string& source) {
  toml::table doc;
  try {
    doc = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    std::ostringstream s;
    s << "TOML syntax error at line " << e.source().begin.line << ", column "
      << e.source().begin.column << ": " << e.description();
    throw RigError("", (source.empty() ? "" : source + ": ") + s.str());
  }

  Rig rig;
  rig.path = source;
  Reader top(&doc, "");
  std::string schema;
  top.string("schema", schema, true);
  if (schema != kRigSchema) {
    throw RigError("schema", "must be \"" + std::string(kRigSchema) + "\", is \"" + schema + "\"");
  }
  std::int64_t version = 0;
  top.integer("version", version, true, std::numeric_limits<std::int64_t>::min(),
              std::numeric_limits<std::int64_t>::max());
  if (version != kRigVersion) {
    throw RigError("version", "unsupported version " + std::to_string(version) +
                                  "; this build reads version " + std::to_string(kRigVersion));
  }
  rig.version = static_cast<int>(version);
  top.string("name", rig.name, true);
  if (rig.name.empty()) throw RigError("name", "must not be empty");
  top.string("description", rig.description, false);

  {
    Reader r(top.table("timing", true), "timing");
    r.real("tick_hz", rig.tick_hz, true, 1000.0, 1e6);
    r.reject_unknown();
  }
  {
    Reader r(top.table("motor", true), "motor");
    MotorConfig& m = rig.motor;
    r.real("resistance_ohm", m.resistance_ohm, true, 0.0, 1e3, true);
    r.real("inductance_h", m.inductance_h, true, 0.0, 10.0, true);
    r.real("thrust_constant_n_a", m.thrust_constant_n_per_a, true, 0.0, 1e4, true);
    r.real("back_emf_v_s_m", m.back_emf_v_s_per_m, true, 0.0, 1e4);
    m.ripple_amplitude_n = 0.0;
    r.real("ripple_n", m.ripple_amplitude_n, false, 0.0, 1e4);
    r.real("ripple_per_a_n_a", m.ripple_per_a_n_per_a, false, 0.0, 1e3);
    r.real("pole_pitch_m", m.pole_pitch_m, m.ripple_amplitude_n > 0.0 || m.ripple_per_a_n_per_a > 0.0, 0.0, 1.0,
           true);
    r.real("ripple_phase_rad", m.ripple_phase_rad, false, -10.0, 10.0);
    std::string constants = "single";
    r.string("constants", constants, false);
    if (constants == "single") {
      m.power_factor = 1.0;
    } else if (constants == "three_phase_peak") {
      m.power_factor = 1.5;
      // amplitude-invariant dq, phase peak: F v = (3/2) e i  =>  K_F = (3/2) K_e
      const double ke = m.thrust_constant_n_per_a / 1.5;
      if (std::abs(m.back_emf_v_s_per_m - ke) > 0.01 * ke) {
        throw RigError("motor.back_emf_v_s_m",
                       "inconsistent with motor.thrust_constant_n_a under constants = \"three_phase_peak\": "
                       "K_e must be K_F / 1.5 = " + fmt(ke) + " V s/m (phase peak) within 1 %, is " +
                           fmt(m.back_emf_v_s_per_m));
      }
    } else {
      throw RigError("motor.constants",
                     "out of range: \"" + constants + "\" not one of \"single\", \"three_phase_peak\"");
    }
    r.reject_unknown();
  }
  {
    Reader r(top.table("power_stage", true), "power_stage");
    PowerStageConfig& p = rig.power_stage;
    r.real("lag_s", p.lag_s, true, 0.0, 0.1);
    r.real("bus_voltage_v", p.bus_voltage_v, false, 0.0, kInf, true);
    r.real("switching_hz", p.switching_hz, false, 100.0, 1e6);
    r.real("dead_time_s", p.dead_time_s, false, 0.0, 0.5 / p.switching_hz, false, true);
    if (p.dead_time_s > 0.0 && std::isinf(p.bus_voltage_v)) {
      throw RigError("power_stage.dead_time_s", "needs a finite power_stage.bus_voltage_v");
    }
    r.real("dead_time_band_a", p.dead_time_band_a, false, 0.0, 100.0, true);
    std::string mod = "none";
    r.string("modulation", mod, false);
    if (mod == "none") {
      p.modulation_factor = 1.0;
    } else if (mod == "svpwm" || mod == "spwm") {
      if (std::isinf(p.bus_voltage_v)) {
        throw RigError("power_stage.modulation", "needs a finite power_stage.bus_voltage_v");
      }
      p.modulation_factor = mod == "svpwm" ? 1.0 / std::sqrt(3.0) : 0.5;
    } else {
      throw RigError("power_stage.modulation",
                     "out of range: \"" + mod + "\" not one of \"none\", \"svpwm\", \"spwm\"");
    }
    r.reject_unknown();
  }
  parse_mechanics(top.table("mechanics", true), base_dir, rig);
  {
    Reader r(top.table("payload", false), "payload");
    r.real("mass_kg", rig.payload_kg, false, 0.0, 1e4);
    r.reject_unknown();
  }
  {
    Reader r(top.table("friction", false), "friction");
    FrictionConfig& f = rig.friction;
    std::string model = "coulomb";
    r.string("model", model, false);
    if (model == "coulomb") {
      f.model = FrictionModel::kCoulomb;
    } else if (model == "lugre") {
      f.model = FrictionModel::kLuGre;
    } else {
      throw RigError("friction.model", "out of range: \"" + model + "\" not one of \"coulomb\", \"lugre\"");
    }
    const bool lugre = f.model == FrictionModel::kLuGre;
    // F_c either given (coulomb_n) or from the guides' normal load (friction_coefficient ...)
    Rig::GuideLoad& gl = rig.guide_load;
    const bool from_load = r.has("friction_coefficient");
    if (from_load && r.has("coulomb_n")) {
      throw RigError("friction.coulomb_n",
                     "not with friction.friction_coefficient: F_c is then mu (m g + attraction_n + preload_n) + "
                     "seal_drag_n; give one or the other");
    }
    for (const char* k : {"attraction_n", "preload_n", "seal_drag_n"}) {
      if (!from_load && r.has(k)) {
        throw RigError(std::string("friction.") + k, "only with friction.friction_coefficient (the normal-load law)");
      }
    }
    if (from_load && r.has("static_n")) {
      throw RigError("friction.static_n",
                     "not with friction.friction_coefficient: F_s = F_c then (no Stribeck hump; F_c follows the load)");
    }
    if (from_load) {
      r.real("friction_coefficient", gl.friction_coefficient, true, 0.0, 0.1, true);
      r.real("attraction_n", gl.attraction_n, false, 0.0, 1e7);
      r.real("preload_n", gl.preload_n, false, 0.0, 1e7);
      r.real("seal_drag_n", gl.seal_drag_n, false, 0.0, 1e4);
    } else {
      r.real("coulomb_n", f.coulomb_n, lugre, 0.0, 1e5, lugre);
    }
    r.real("viscous_n_s_m", f.viscous_n_s_per_m, false, 0.0, 1e6);
    for (const char* k : {"static_n", "stribeck_velocity_m_s", "stiffness_n_m", "damping_n_s_m"}) {
      if (!lugre && r.has(k)) {
        throw RigError(std::string("friction.") + k, "only with friction.model = \"lugre\" (model is \"coulomb\")");
      }
    }
    if (lugre) {
      f.static_n = f.coulomb_n;
      if (!from_load) r.real("static_n", f.static_n, false, f.coulomb_n, 1e5);
      r.real("stribeck_velocity_m_s", f.stribeck_velocity_m_s, false, 0.0, 10.0, true);
      r.real("stiffness_n_m", f.stiffness_n_per_m, true, 0.0, 1e12, true);
      r.real("damping_n_s_m", f.damping_n_s_per_m, false, 0.0, 1e7);
    }
    r.reject_unknown();
    if (lugre && rig.mechanics_kind == MechanicsKind::kFlexible && rig.flexible.guide_c_x_n_s_m != 0.0) {
      throw RigError("mechanics.guide_joint.c_x_n_s_m",
                     "must be 0 with friction.model = \"lugre\": the guides' X damping is then the "
                     "pre-rolling damping friction.damping_n_s_m (a viscous C_x would act in gross sliding too)");
    }
  }
  {
    Reader r(top.table("encoder", false), "encoder");
    r.real("resolution_m", rig.encoder.resolution_m, false, 0.0, 1e-3);
    r.string("point", rig.encoder.point, false);
    std::int64_t lat = 0;
    r.integer("latency_ticks", lat, false, 0, kMaxLatencyTicks);
    rig.encoder.latency_ticks = static_cast<std::uint32_t>(lat);
    r.reject_unknown();
  }
  {
    Reader r(top.table("current_sensor", false), "current_sensor");
    CurrentSensorConfig& c = rig.current_sensor;
    r.real("noise_sigma_a", c.noise_sigma_a, false, 0.0, 100.0);
    r.real("resolution_a", c.resolution_a, false, 0.0, 10.0);
    std::int64_t lat = 0;
    r.integer("latency_ticks", lat, false, 0, kMaxLatencyTicks);
    c.latency_ticks = static_cast<std::uint32_t>(lat);
    r.reject_unknown();
  }
  {
    Reader r(top.table("interferometer", false), "interferometer");
    InterferometerConfig& i = rig.interferometer;
    r.real("resolution_m", i.resolution_m, false, 0.0, 1e-3);
    r.real("noise_sigma_m", i.noise_sigma_m, false, 0.0, 1e-3);
    std::int64_t seed = 0, div = 1;
    r.integer("seed", seed, false, 0, std::numeric_limits<std::int64_t>::max());
    r.integer("divider", div, false, 1, 1000000);
    i.seed = static_cast<std::uint64_t>(seed);
    i.divider = static_cast<std::uint32_t>(div);
    r.string("point", i.point, false);
    r.reject_unknown();
  }
  parse_drive(top.table("drive", false), rig);
  top.reject_unknown();
  return rig;
}

Rig load_rig(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw RigError("", "cannot open rig file " + path);
  std::ostringstream s;
  s << f.rdbuf();
  const std::string dir = std::filesystem::path(path).parent_path().string();
  return parse_rig(s.str(), dir.empty() ? "." : dir, path);
}

std::vector<std::string> list_rigs(const std::string& rig_dir) {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(rig_dir, ec)) {
    if (e.is_regular_file() && e.path().extension() == ".toml") out.push_back(e.path().stem().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

Rig load_rig_by_name(const std::string& name, const std::string& rig_dir) {
  const std::string path = (std::filesystem::path(rig_dir) / (name + ".toml")).string();
  if (name.empty() || name.find('/') != std::string::npos || !std::filesystem::exists(path)) {
    std::string avail;
    for (const auto& n : list_rigs(rig_dir)) avail += (avail.empty() ? "" : ", ") + n;
    throw RigError("", "no rig named \"" + name + "\" in " + rig_dir + " (available: " + avail + ")");
  }
  Rig rig = load_rig(path);
  if (rig.name != name) {
    throw RigError("name", "\"" + rig.name + "\" does not match the file name " + name + ".toml");
  }
  return rig;
}

Rig Rig::with_payload(double kg) const {
  if (!(std::isfinite(kg) && kg >= 0.0 && kg <= 1e4)) {
    throw RigError("payload.mass_kg", "out of range: " + fmt(kg) + " not in [0, 10000]");
  }
  Rig r = *this;
  r.payload_kg = kg;
  return r;
}

ModalModel Rig::build_modal_model() const {
  switch (mechanics_kind) {
    case MechanicsKind::kRigid:
      return build_rigid_modal_model(rigid_mass_kg + payload_kg);
    case MechanicsKind::kFlexible: {
      FlexibleMechanicsConfig c = flexible;
      c.payload_mass_kg = payload_kg;
      return build_flexible_modal_model(c);
    }
    case MechanicsKind::kModalFile:
      return payload_kg > 0.0 ? add_point_mass(modal_file_model, "payload", payload_kg)
                              : modal_file_model;
  }
  throw RigError("mechanics.model", "unknown mechanics kind");
}

static_assert(kMaxFlexibleModes + 1 == kMaxModes, "the flexible builder keeps at most the plant's modes less the rigid one");

PlantConfig Rig::plant_config() const {
  PlantConfig c;
  c.tick_s = 1.0 / tick_hz;
  c.motor = motor;
  c.power_stage = power_stage;
  c.friction = friction;
  c.encoder = encoder;
  c.interferometer = interferometer;
  c.current_sensor = current_sensor;
  c.mechanics = build_modal_model();
  if (mechanics_kind == MechanicsKind::kFlexible && flexible.stroke_positions > 0) {
    FlexibleMechanicsConfig fc = flexible;
    fc.payload_mass_kg = payload_kg;
    c.stroke = build_flexible_stroke_schedule(fc);
  }
  if (guide_load.friction_coefficient > 0.0) {
    // the catalogue law on the normal load of the moving mass (payload included)
    const double w_n = c.mechanics.total_mass_kg * kGravity_m_s2 + guide_load.attraction_n + guide_load.preload_n;
    c.friction.coulomb_n = guide_load.friction_coefficient * w_n + guide_load.seal_drag_n;
    if (c.friction.model == FrictionModel::kLuGre) c.friction.static_n = c.friction.coulomb_n;
    if (c.friction.model == FrictionModel::kLuGre && !(c.friction.coulomb_n > 0.0)) {
      throw RigError("friction.friction_coefficient", "the normal-load law gives F_c = 0; LuGre needs F_c > 0");
    }
  }
  if (!c.mechanics.shapes.count(encoder.point)) {
    throw RigError("encoder.point", "the mechanics have no point \"" + encoder.point + "\"");
  }
  if (!c.mechanics.shapes.count(interferometer.point)) {
    throw RigError("interferometer.point",
                   "the mechanics have no point \"" + interferometer.point + "\"");
  }
  if (c.mechanics.omega_rad_s.size() > kMaxModes) {
    throw RigError("mechanics", "the model has " + std::to_string(c.mechanics.omega_rad_s.size()) +
                                    " modes; the plant takes at most " + std::to_string(kMaxModes));
  }
  return c;
}

Plant Rig::make_plant() const { return Plant(plant_config()); }

double Rig::guide_normal_load_n() const {
  return build_modal_model().total_mass_kg * kGravity_m_s2 + guide_load.attraction_n + guide_load.preload_n;
}

bool Rig::has_drive_param(const std::string& n) const {
  return std::any_of(drive.begin(), drive.end(), [&](const auto& p) { return p.first == n; });
}

double Rig::drive_param(const std::string& n) const {
  for (const auto& [k, v] : drive) {
    if (k == n) return v;
  }
  throw RigError("drive." + n, "missing required value");
}

ModalModel add_point_mass(const ModalModel& m, const std::string& point, double mass_kg) {
  if (!(std::isfinite(mass_kg) && mass_kg >= 0.0)) {
    throw RigError("payload.mass_kg", "out of range: must be finite and >= 0");
  }
  auto it = m.shapes.find(point);
  if (it == m.shapes.end()) throw RigError("", "modal model has no point \"" + point + "\"");
  const Eigen::Index n = m.omega_rad_s.size();
  if (mass_kg == 0.0 || n == 0) return m;
  const Eigen::VectorXd& phi = it->second;
  const Eigen::MatrixXd k = m.omega_rad_s.array().square().matrix().asDiagonal();
  const Eigen::MatrixXd mm = Eigen::MatrixXd::Identity(n, n) + mass_kg * phi * phi.transpose();
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(k, mm);
  if (es.info() != Eigen::Success) throw RigError("payload.mass_kg", "modal re-solve failed");
  Eigen::MatrixXd v = es.eigenvectors();  // v^T mm v = I, ascending eigenvalues
  const double total = m.total_mass_kg + mass_kg;
  const bool rigid0 = m.omega_rad_s[0] == 0.0;
  if (rigid0) {  // exact rigid mode: q = e0 * sqrt(m / (m + dm))
    v.col(0).setZero();
    v(0, 0) = std::sqrt(m.total_mass_kg / total);
  }
  for (Eigen::Index j = rigid0 ? 1 : 0; j < n; ++j) {  // sign: motor participation >= 0
    const auto pm = m.shapes.at("motor");
    if (pm.dot(v.col(j)) < 0.0) v.col(j) *= -1.0;
  }
  ModalModel out;
  out.omega_rad_s = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  if (rigid0) out.omega_rad_s[0] = 0.0;
  out.damping = m.damping.size() ? Eigen::MatrixXd(v.transpose() * m.damping * v)
                                 : Eigen::MatrixXd::Zero(n, n);
  for (const auto& [p, s] : m.shapes) out.shapes[p] = v.transpose() * s;
  if (rigid0) {
    for (auto& [p, s] : out.shapes) s[0] = 1.0 / std::sqrt(total);
  }
  out.total_mass_kg = total;
  out.modal_mass_kg.resize(n);
  const Eigen::VectorXd& sm = out.shapes.at("motor");
  for (Eigen::Index j = 0; j < n; ++j) {
    out.modal_mass_kg[j] = sm[j] != 0.0 ? 1.0 / (sm[j] * sm[j]) : kInf;
  }
  return out;
}


namespace {
// Anchor for dladdr: the object (program or shared library) that holds this code.
void rig_dir_anchor() {}
}  // namespace

std::string runtime_rig_dir() {
  if (const char* env = std::getenv("FEEDRIG_RIG_DIR"); env != nullptr && *env != '\0') return env;
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&rig_dir_anchor), &info) != 0 && info.dli_fname != nullptr) {
    std::error_code ec;
    const std::filesystem::path self = std::filesystem::canonical(info.dli_fname, ec);
    if (!ec) {
      const std::filesystem::path installed = self.parent_path().parent_path() / "share" / "feedrig" / "rigs";
      if (std::filesystem::is_directory(installed, ec)) return installed.string();
    }
  }
  return FEEDRIG_RIG_DIR;
}

Rig load_rig_spec(const std::string& spec, const std::string& rig_dir) {
  const bool is_path = spec.find('/') != std::string::npos ||
                       (spec.size() > 5 && spec.compare(spec.size() - 5, 5, ".toml") == 0);
  if (is_path) return load_rig(spec);
  return load_rig_by_name(spec, rig_dir.empty() ? runtime_rig_dir() : rig_dir);
}

}  // namespace feedrig::sim
