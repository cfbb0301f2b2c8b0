#include "feedrig/sim/mechanics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <sstream>

namespace feedrig::sim {

namespace {

std::string join_key(const std::string& prefix, const std::string& key) {
  return prefix.empty() ? key : prefix + "." + key;
}

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

// ---------------------------------------------------------------------------
// Validation
class Checker {
 public:
  explicit Checker(std::string prefix) : prefix_(std::move(prefix)) {}
  void finite(const std::string& key, double v) const {
    if (!std::isfinite(v)) fail(key, "must be a finite number");
  }
  void positive(const std::string& key, double v) const {
    finite(key, v);
    if (!(v > 0.0)) fail(key, "must be > 0 (got " + fmt(v) + ")");
  }
  void non_negative(const std::string& key, double v) const {
    finite(key, v);
    if (!(v >= 0.0)) fail(key, "must be >= 0 (got " + fmt(v) + ")");
  }
  void within(const std::string& key, double v, double lo, double hi, const std::string& what) const {
    finite(key, v);
    if (!(v >= lo && v <= hi)) fail(key, "must lie " + what + " [" + fmt(lo) + ", " + fmt(hi) + "] (got " + fmt(v) + ")");
  }
  void int_at_least(const std::string& key, int v, int lo) const {
    if (v < lo) fail(key, "must be >= " + std::to_string(lo) + " (got " + std::to_string(v) + ")");
  }
  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw RigError(join_key(prefix_, key), what);
  }

 private:
  std::string prefix_;
};

void check_body(const Checker& ck, const std::string& name, const fe::BeamBody& b, int cb_modes) {
  ck.positive(name + ".length_m", b.length_m);
  ck.positive(name + ".width_m", b.width_m);
  ck.positive(name + ".height_m", b.height_m);
  ck.positive(name + ".youngs_modulus_pa", b.youngs_modulus_pa);
  ck.positive(name + ".density_kg_m3", b.density_kg_m3);
  ck.int_at_least(name + ".elements", b.elements, 1);
  ck.int_at_least(name + ".cb_modes", cb_modes, 0);
}

}  // namespace

void validate_flexible_mechanics(const FlexibleMechanicsConfig& c, const std::string& key_prefix) {
  const Checker ck(key_prefix);
  check_body(ck, "workbench", c.workbench, c.workbench_cb_modes);
  check_body(ck, "rail", c.rail, c.rail_cb_modes);
  const double lw = c.workbench.length_m, lr = c.rail.length_m;
  if (c.rail_bolt_x_m.empty()) ck.fail("rail.bolt_x_m", "needs at least one bolt to the bed");
  for (double x : c.rail_bolt_x_m) ck.within("rail.bolt_x_m", x, 0.0, lr, "on the rail");
  ck.within("rail.workbench_x_m", c.rail_workbench_x_m, -lw, lr, "in");
  if (c.slider_x_m.size() < 2) ck.fail("sliders.x_m", "needs at least two sliders (else the workbench pitch is free)");
  for (double x : c.slider_x_m) {
    ck.within("sliders.x_m", x, 0.0, lw, "on the workbench");
    ck.within("sliders.x_m", c.rail_workbench_x_m + x, 0.0, lr,
              "on the rail (rail.workbench_x_m + x) within");
  }
  {
    std::vector<double> s = c.slider_x_m;
    std::sort(s.begin(), s.end());
    for (std::size_t i = 1; i < s.size(); ++i)
      if (s[i] - s[i - 1] <= 1e-9 * lw) ck.fail("sliders.x_m", "slider positions must be distinct");
  }
  ck.positive("sliders.mass_kg", c.slider_mass_kg);
  ck.positive("mover.mass_kg", c.mover_mass_kg);
  ck.within("mover.x_m", c.mover_x_m, 0.0, lw, "on the workbench");
  ck.non_negative("mover.inertia_kg_m2", c.mover_inertia_kg_m2);
  ck.within("mover.thrust_z_m", c.mover_thrust_z_m, -1.0, 1.0, "in");
  ck.non_negative("payload.mass_kg", c.payload_mass_kg);
  ck.within("payload.x_m", c.payload_x_m, 0.0, lw, "on the workbench");
  ck.within("payload.z_m", c.payload_z_m, -1.0, 1.0, "in");
  ck.within("payload.inertia_kg_m2", c.payload_inertia_kg_m2, 0.0, 1e3, "in");
  ck.within("workbench.rayleigh_beta_s", c.workbench_rayleigh_beta_s, 0.0, 1e-2, "in");
  ck.within("rail.rayleigh_beta_s", c.rail_rayleigh_beta_s, 0.0, 1e-2, "in");
  for (const auto& [k, x] : {std::pair<const char*, double>{"mirror.x_m", c.mirror_x_m}, {"encoder.x_m", c.encoder_x_m}}) {
    ck.finite(k, x);
    if (!(x >= 0.0 && x <= lw))
      ck.fail(k, "the sensor at x " + fmt(x) + " m is off the workbench it sits on, which spans [0, " + fmt(lw) +
                     "] m (workbench.length_m = " + fmt(lw) + "); give x_m in that range, or from_end_m (the distance " +
                     "from the workbench's end face at x = length_m) to keep it there when the length changes");
  }
  ck.within("mirror.z_m", c.mirror_z_m, -1.0, 1.0, "in");
  ck.within("encoder.z_m", c.encoder_z_m, -1.0, 1.0, "in");
  ck.positive("guide_joint.k_y_n_m", c.guide_k_y_n_m);
  ck.positive("guide_joint.k_z_n_m", c.guide_k_z_n_m);
  ck.non_negative("guide_joint.c_x_n_s_m", c.guide_c_x_n_s_m);
  ck.non_negative("guide_joint.c_y_n_s_m", c.guide_c_y_n_s_m);
  ck.non_negative("guide_joint.c_z_n_s_m", c.guide_c_z_n_s_m);
  ck.positive("bench_joint.k_normal_n_m", c.bench_k_normal_n_m);
  ck.positive("bench_joint.k_parallel_n_m", c.bench_k_parallel_n_m);
  ck.non_negative("bench_joint.c_normal_n_s_m", c.bench_c_normal_n_s_m);
  ck.non_negative("bench_joint.c_parallel_n_s_m", c.bench_c_parallel_n_s_m);
  ck.int_at_least("modes", c.modes, 0);  // the upper end (the modes the FE model has): build_flexible_modal_model
  ck.within("participation_tol", c.participation_tol, 0.0, 1.0, "in");
  ck.positive("scale.joint_stiffness", c.joint_stiffness_scale);
  ck.positive("scale.body_stiffness", c.body_stiffness_scale);
  if (c.stroke_positions != 0) {
    ck.within("stroke.positions", static_cast<double>(c.stroke_positions), 2.0, 128.0, "(0 = off) in");
    if (!(c.stroke_to_m > c.stroke_from_m)) ck.fail("stroke.to_m", "must be > stroke.from_m");
    for (const char* k : {"stroke.from_m", "stroke.to_m"}) {
      const double w = std::string(k) == "stroke.from_m" ? c.stroke_from_m : c.stroke_to_m;
      for (double x : c.slider_x_m)
        ck.within(k, w + x, 0.0, lr, "with every slider on the rail: x + sliders.x_m in");
    }
    if (c.rail_workbench_x_m < c.stroke_from_m || c.rail_workbench_x_m > c.stroke_to_m)
      ck.fail("rail.workbench_x_m", "must lie within [stroke.from_m, stroke.to_m] (the table starts there)");
  }
}

// ---------------------------------------------------------------------------
// TOML parsing
namespace {

class TableReader {
 public:
  TableReader(const toml::table& t, std::string prefix) : t_(t), prefix_(std::move(prefix)) {}

  std::string key(const std::string& k) const { return join_key(prefix_, k); }

  void real(const std::string& k, double& dst) {
    seen_.insert(k);
    const toml::node* n = t_.get(k);
    if (!n) return;
    if (auto f = n->as_floating_point()) {
      dst = f->get();
    } else if (auto i = n->as_integer()) {
      dst = static_cast<double>(i->get());
    } else {
      throw RigError(key(k), "must be a number");
    }
  }
  void integer(const std::string& k, int& dst) {
    seen_.insert(k);
    const toml::node* n = t_.get(k);
    if (!n) return;
    auto i = n->as_integer();
    if (!i) throw RigError(key(k), "must be an integer");
    const auto v = i->get();
    if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max())
      throw RigError(key(k), "integer out of range");
    dst = static_cast<int>(v);
  }
  void reals(const std::string& k, std::vector<double>& dst) {
    seen_.insert(k);
    const toml::node* n = t_.get(k);
    if (!n) return;
    auto a = n->as_array();
    if (!a) throw RigError(key(k), "must be an array of numbers");
    std::vector<double> v;
    for (std::size_t i = 0; i < a->size(); ++i) {
      const toml::node& e = (*a)[i];
      if (auto f = e.as_floating_point()) {
        v.push_back(f->get());
      } else if (auto in = e.as_integer()) {
        v.push_back(static_cast<double>(in->get()));
      } else {
        throw RigError(key(k), "element " + std::to_string(i) + " must be a number");
      }
    }
    dst = std::move(v);
  }
  // Sub-table (nullptr-safe: returns an empty table if missing).
  const toml::table& sub(const std::string& k) {
    seen_.insert(k);
    const toml::node* n = t_.get(k);
    if (!n) return empty_;
    auto tb = n->as_table();
    if (!tb) throw RigError(key(k), "must be a table");
    return *tb;
  }
  void reject_unknown() const {
    for (const auto& [k, v] : t_) {
      (void)v;
      const std::string s(k.str());
      if (!seen_.count(s)) throw RigError(key(s), "unknown key");
    }
  }

 private:
  const toml::table& t_;
  std::string prefix_;
  std::set<std::string> seen_;
  toml::table empty_;
};

void read_body(TableReader& parent, const std::string& name, fe::BeamBody& b, int& cb_modes, double* beta,
               FlexibleMechanicsConfig* rail_extra) {
  TableReader r(parent.sub(name), parent.key(name));
  r.real("length_m", b.length_m);
  r.real("width_m", b.width_m);
  r.real("height_m", b.height_m);
  r.real("youngs_modulus_pa", b.youngs_modulus_pa);
  r.real("density_kg_m3", b.density_kg_m3);
  r.integer("elements", b.elements);
  r.integer("cb_modes", cb_modes);
  r.real("rayleigh_beta_s", *beta);
  if (rail_extra) {
    r.reals("bolt_x_m", rail_extra->rail_bolt_x_m);
    r.real("workbench_x_m", rail_extra->rail_workbench_x_m);
  }
  r.reject_unknown();
}

// A sensor on the workbench: x_m (from the workbench's left end) or from_end_m (from its
// end face at x = length_m: the placement that follows the workbench's length), not both.
void read_sensor(TableReader& parent, const std::string& name, double workbench_length_m, double& x_m,
                 double& z_m) {
  TableReader r(parent.sub(name), parent.key(name));
  const toml::table& t = parent.sub(name);
  const bool has_x = t.contains("x_m"), has_end = t.contains("from_end_m");
  double from_end_m = 0.0;
  r.real("x_m", x_m);
  r.real("from_end_m", from_end_m);
  r.real("z_m", z_m);
  r.reject_unknown();
  if (has_x && has_end)
    throw RigError(r.key("from_end_m"), "not with " + r.key("x_m") + ": give the position once (x_m from the "
                                        "workbench's left end, or from_end_m from its end face)");
  if (has_end) {
    const double lw = workbench_length_m;
    if (!std::isfinite(from_end_m) || !(from_end_m >= 0.0 && from_end_m <= lw))
      throw RigError(r.key("from_end_m"),
                     "the sensor at " + fmt(from_end_m) + " m from the end face is off the workbench it sits on, "
                     "which is " + fmt(lw) + " m long (workbench.length_m): from_end_m must lie in [0, " + fmt(lw) + "]");
    x_m = lw - from_end_m;
  }
}

}  // namespace

FlexibleMechanicsConfig parse_flexible_mechanics(const toml::table& t, const std::string& key_prefix) {
  FlexibleMechanicsConfig c;
  TableReader top(t, key_prefix);
  top.integer("modes", c.modes);
  top.real("participation_tol", c.participation_tol);
  read_body(top, "workbench", c.workbench, c.workbench_cb_modes, &c.workbench_rayleigh_beta_s, nullptr);
  read_body(top, "rail", c.rail, c.rail_cb_modes, &c.rail_rayleigh_beta_s, &c);
  {
    TableReader r(top.sub("sliders"), top.key("sliders"));
    r.reals("x_m", c.slider_x_m);
    r.real("mass_kg", c.slider_mass_kg);
    r.reject_unknown();
  }
  {
    TableReader r(top.sub("mover"), top.key("mover"));
    r.real("mass_kg", c.mover_mass_kg);
    r.real("x_m", c.mover_x_m);
    r.real("inertia_kg_m2", c.mover_inertia_kg_m2);
    r.real("thrust_z_m", c.mover_thrust_z_m);
    r.reject_unknown();
  }
  {
    TableReader r(top.sub("payload"), top.key("payload"));
    r.real("mass_kg", c.payload_mass_kg);
    r.real("x_m", c.payload_x_m);
    r.real("z_m", c.payload_z_m);
    r.real("inertia_kg_m2", c.payload_inertia_kg_m2);
    r.reject_unknown();
  }
  read_sensor(top, "mirror", c.workbench.length_m, c.mirror_x_m, c.mirror_z_m);
  read_sensor(top, "encoder", c.workbench.length_m, c.encoder_x_m, c.encoder_z_m);
  {
    TableReader r(top.sub("guide_joint"), top.key("guide_joint"));
    r.real("k_y_n_m", c.guide_k_y_n_m);
    r.real("k_z_n_m", c.guide_k_z_n_m);
    r.real("c_x_n_s_m", c.guide_c_x_n_s_m);
    r.real("c_y_n_s_m", c.guide_c_y_n_s_m);
    r.real("c_z_n_s_m", c.guide_c_z_n_s_m);
    r.reject_unknown();
  }
  {
    TableReader r(top.sub("bench_joint"), top.key("bench_joint"));
    r.real("k_normal_n_m", c.bench_k_normal_n_m);
    r.real("k_parallel_n_m", c.bench_k_parallel_n_m);
    r.real("c_normal_n_s_m", c.bench_c_normal_n_s_m);
    r.real("c_parallel_n_s_m", c.bench_c_parallel_n_s_m);
    r.reject_unknown();
  }
  {
    TableReader r(top.sub("stroke"), top.key("stroke"));
    r.real("from_m", c.stroke_from_m);
    r.real("to_m", c.stroke_to_m);
    r.integer("positions", c.stroke_positions);
    r.reject_unknown();
  }
  {
    TableReader r(top.sub("scale"), top.key("scale"));
    r.real("joint_stiffness", c.joint_stiffness_scale);
    r.real("body_stiffness", c.body_stiffness_scale);
    r.reject_unknown();
  }
  top.reject_unknown();
  validate_flexible_mechanics(c, key_prefix);
  return c;
}

// ---------------------------------------------------------------------------
// Craig-Bampton
ReducedBody craig_bampton(const Eigen::MatrixXd& K, const Eigen::MatrixXd& M,
                          const std::vector<int>& boundary, const std::vector<int>& clamped,
                          int n_modes) {
  const int n = static_cast<int>(K.rows());
  std::vector<char> kind(n, 'i');  // i interior, b boundary, c clamped
  for (int d : clamped) kind[d] = 'c';
  std::vector<int> bnd;
  for (int d : boundary)
    if (kind[d] == 'i') {
      kind[d] = 'b';
      bnd.push_back(d);
    }
  std::vector<int> inner;
  for (int d = 0; d < n; ++d)
    if (kind[d] == 'i') inner.push_back(d);
  const int nb = static_cast<int>(bnd.size()), ni = static_cast<int>(inner.size());

  ReducedBody r;
  r.boundary = bnd;
  r.coord_dof = bnd;
  if (n_modes < 0) {
    r.T = Eigen::MatrixXd::Zero(n, nb + ni);
    for (int i = 0; i < nb; ++i) r.T(bnd[i], i) = 1.0;
    for (int i = 0; i < ni; ++i) {
      r.T(inner[i], nb + i) = 1.0;
      r.coord_dof.push_back(inner[i]);
    }
  } else {
    const int nm = std::min(n_modes, ni);
    r.T = Eigen::MatrixXd::Zero(n, nb + nm);
    for (int i = 0; i < nb; ++i) r.T(bnd[i], i) = 1.0;
    if (ni > 0) {
      const Eigen::MatrixXd kii = fe::select(K, inner, inner), kib = fe::select(K, inner, bnd);
      const Eigen::MatrixXd mii = fe::select(M, inner, inner);
      Eigen::LLT<Eigen::MatrixXd> llt(kii);
      if (llt.info() != Eigen::Success)
        throw std::runtime_error("craig_bampton: interior stiffness not positive definite (body not held by its interface)");
      const Eigen::MatrixXd psi = -llt.solve(kib);
      Eigen::MatrixXd phi(ni, 0);
      if (nm > 0) {
        Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(kii, mii);
        if (es.info() != Eigen::Success) throw std::runtime_error("craig_bampton: eigensolver failed");
        phi = es.eigenvectors().leftCols(nm);
      }
      for (int i = 0; i < ni; ++i) {
        for (int j = 0; j < nb; ++j) r.T(inner[i], j) = psi(i, j);
        for (int j = 0; j < nm; ++j) r.T(inner[i], nb + j) = phi(i, j);
      }
    }
    for (int j = 0; j < nm; ++j) r.coord_dof.push_back(-1);
  }
  r.K = r.T.transpose() * K * r.T;
  r.M = r.T.transpose() * M * r.T;
  r.K = 0.5 * (r.K + r.K.transpose()).eval();
  r.M = 0.5 * (r.M + r.M.transpose()).eval();
  return r;
}

// ---------------------------------------------------------------------------
// Assembly
namespace {

struct BodyInGlobal {
  ReducedBody red;
  std::vector<double> node_x;
  int offset = 0;
  std::vector<int> coord_of_dof;  // body DOF -> reduced coordinate (physical) or -1
  std::vector<char> clamped;      // body DOF clamped?

  // Linear functional (global row) of a body DOF; zero if clamped.
  void add(Eigen::RowVectorXd& row, int node, int dof, double w) const {
    const int d = fe::dof_index(node, dof);
    if (clamped[d]) return;
    const int c = coord_of_dof[d];
    if (c < 0) throw std::logic_error("mechanics: interface DOF is not a boundary DOF");
    row[offset + c] += w;
  }
};

BodyInGlobal make_body(const fe::BeamBody& b, double stiffness_scale, const std::vector<double>& interface_x,
                       const std::vector<double>& clamp_x, int cb_modes, Reduction red) {
  std::vector<double> req = interface_x;
  req.insert(req.end(), clamp_x.begin(), clamp_x.end());
  BodyInGlobal g;
  g.node_x = fe::make_mesh(b.length_m, b.elements, req);
  const fe::BeamModel m = fe::assemble_beam(b, g.node_x, stiffness_scale);
  std::vector<int> boundary, clamped;
  for (double x : clamp_x) {
    const int nd = fe::find_node(g.node_x, x);
    for (int k = 0; k < fe::kDofPerNode; ++k) clamped.push_back(fe::dof_index(nd, k));
  }
  std::set<int> nodes;
  for (double x : interface_x) nodes.insert(fe::find_node(g.node_x, x));
  for (int nd : nodes)
    for (int k = 0; k < fe::kDofPerNode; ++k) boundary.push_back(fe::dof_index(nd, k));
  g.red = craig_bampton(m.K, m.M, boundary, clamped, red == Reduction::kFull ? -1 : cb_modes);
  g.coord_of_dof.assign(m.dofs(), -1);
  for (std::size_t i = 0; i < g.red.coord_dof.size(); ++i)
    if (g.red.coord_dof[i] >= 0) g.coord_of_dof[g.red.coord_dof[i]] = static_cast<int>(i);
  g.clamped.assign(m.dofs(), 0);
  for (int d : clamped) g.clamped[d] = 1;
  return g;
}

void add_spring(Eigen::MatrixXd& K, const Eigen::RowVectorXd& a, const Eigen::RowVectorXd& b, double k) {
  const Eigen::RowVectorXd d = a - b;
  K.noalias() += k * d.transpose() * d;
}

}  // namespace

AssembledMechanics assemble_flexible_mechanics(const FlexibleMechanicsConfig& c, Reduction r) {
  validate_flexible_mechanics(c);
  const std::vector<double> wb_if = [&] {
    std::vector<double> v = c.slider_x_m;
    v.insert(v.end(), {c.mover_x_m, c.payload_x_m, c.mirror_x_m, c.encoder_x_m});
    return v;
  }();
  std::vector<double> rail_if;
  for (double x : c.slider_x_m) rail_if.push_back(c.rail_workbench_x_m + x);

  BodyInGlobal wb = make_body(c.workbench, c.body_stiffness_scale, wb_if, {}, c.workbench_cb_modes, r);
  BodyInGlobal rail = make_body(c.rail, c.body_stiffness_scale, rail_if, c.rail_bolt_x_m, c.rail_cb_modes, r);
  const int nw = static_cast<int>(wb.red.K.rows()), nr = static_cast<int>(rail.red.K.rows());
  const int ns = static_cast<int>(c.slider_x_m.size());
  wb.offset = 0;
  rail.offset = nw;
  const int slider0 = nw + nr;
  const int n = slider0 + 2 * ns;

  AssembledMechanics a;
  a.M = Eigen::MatrixXd::Zero(n, n);
  a.K = Eigen::MatrixXd::Zero(n, n);
  a.C = Eigen::MatrixXd::Zero(n, n);
  a.M.topLeftCorner(nw, nw) = wb.red.M;
  a.K.topLeftCorner(nw, nw) = wb.red.K;
  a.M.block(nw, nw, nr, nr) = rail.red.M;
  a.K.block(nw, nw, nr, nr) = rail.red.K;

  const auto row = [n] { return Eigen::RowVectorXd::Zero(n).eval(); };
  // Point functionals on the workbench: X at height z above the neutral axis, Z.
  const auto wb_x = [&](double x, double z) {
    Eigen::RowVectorXd v = row();
    const int nd = fe::find_node(wb.node_x, x);
    wb.add(v, nd, fe::kU, 1.0);
    if (z != 0.0) wb.add(v, nd, fe::kTheta, -z);
    return v;
  };
  const auto wb_z = [&](double x) {
    Eigen::RowVectorXd v = row();
    wb.add(v, fe::find_node(wb.node_x, x), fe::kW, 1.0);
    return v;
  };
  const auto wb_th = [&](double x) {
    Eigen::RowVectorXd v = row();
    wb.add(v, fe::find_node(wb.node_x, x), fe::kTheta, 1.0);
    return v;
  };
  const double rail_top = 0.5 * c.rail.height_m, wb_bottom = -0.5 * c.workbench.height_m;
  const auto rail_x = [&](double x) {
    Eigen::RowVectorXd v = row();
    const int nd = fe::find_node(rail.node_x, x);
    rail.add(v, nd, fe::kU, 1.0);
    rail.add(v, nd, fe::kTheta, -rail_top);
    return v;
  };
  const auto rail_z = [&](double x) {
    Eigen::RowVectorXd v = row();
    rail.add(v, fe::find_node(rail.node_x, x), fe::kW, 1.0);
    return v;
  };
  const auto unit = [&](int i) {
    Eigen::RowVectorXd v = row();
    v[i] = 1.0;
    return v;
  };

  // Rigid parts as lumped masses on workbench nodes.
  const auto lumped = [&](double x, double m, double j) {
    add_spring(a.M, wb_x(x, 0.0), row(), m);
    add_spring(a.M, wb_z(x), row(), m);
    if (j > 0.0) add_spring(a.M, wb_th(x), row(), j);
  };
  lumped(c.mover_x_m, c.mover_mass_kg, c.mover_inertia_kg_m2);
  // The payload: a rigid body bolted at payload_x_m with its centre of gravity
  // payload_z_m above the neutral axis (X displacement u - z theta there) and
  // rotary inertia J about Y through it. No payload mass: no payload (its
  // inertia and height are ignored).
  if (c.payload_mass_kg > 0.0) {
    add_spring(a.M, wb_x(c.payload_x_m, c.payload_z_m), row(), c.payload_mass_kg);
    add_spring(a.M, wb_z(c.payload_x_m), row(), c.payload_mass_kg);
    if (c.payload_inertia_kg_m2 > 0.0) add_spring(a.M, wb_th(c.payload_x_m), row(), c.payload_inertia_kg_m2);
  }
  // Structural damping of the bodies (stiffness-proportional Rayleigh).
  if (c.workbench_rayleigh_beta_s > 0.0) a.C.topLeftCorner(nw, nw) += c.workbench_rayleigh_beta_s * wb.red.K;
  if (c.rail_rayleigh_beta_s > 0.0) a.C.block(nw, nw, nr, nr) += c.rail_rayleigh_beta_s * rail.red.K;

  const double sk = c.joint_stiffness_scale;
  Eigen::RowVectorXd guide = row();
  for (int s = 0; s < ns; ++s) {
    const double xw = c.slider_x_m[s], xr = c.rail_workbench_x_m + xw;
    const Eigen::RowVectorXd sx = unit(slider0 + 2 * s), sz = unit(slider0 + 2 * s + 1);
    a.M(slider0 + 2 * s, slider0 + 2 * s) += c.slider_mass_kg;
    a.M(slider0 + 2 * s + 1, slider0 + 2 * s + 1) += c.slider_mass_kg;
    // Workbench-slider joint at the workbench's lower surface.
    const Eigen::RowVectorXd bx = wb_x(xw, wb_bottom), bz = wb_z(xw);
    add_spring(a.K, bx, sx, sk * c.bench_k_parallel_n_m);
    add_spring(a.C, bx, sx, c.bench_c_parallel_n_s_m);
    add_spring(a.K, bz, sz, sk * c.bench_k_normal_n_m);
    add_spring(a.C, bz, sz, c.bench_c_normal_n_s_m);
    // Guide slide joint at the rail's top surface: Z spring + damper, X damper only.
    add_spring(a.K, sz, rail_z(xr), sk * c.guide_k_z_n_m);
    add_spring(a.C, sz, rail_z(xr), c.guide_c_z_n_s_m);
    add_spring(a.C, sx, rail_x(xr), c.guide_c_x_n_s_m);
    guide += sx / static_cast<double>(ns);
  }

  a.workbench_coords = nw;
  a.slider_coords = 2 * ns;
  a.rigid = Eigen::VectorXd::Zero(n);
  for (std::size_t i = 0; i < wb.red.coord_dof.size(); ++i) {
    const int d = wb.red.coord_dof[i];
    if (d >= 0 && d % fe::kDofPerNode == fe::kU) a.rigid[static_cast<int>(i)] = 1.0;
  }
  for (int s = 0; s < ns; ++s) a.rigid[slider0 + 2 * s] = 1.0;

  a.points["motor"] = wb_x(c.mover_x_m, c.mover_thrust_z_m);  // the thrust line
  a.points["payload"] = wb_x(c.payload_x_m, c.payload_mass_kg > 0.0 ? c.payload_z_m : 0.0);  // its CoG
  a.points["mirror"] = wb_x(c.mirror_x_m, c.mirror_z_m);
  a.points["encoder"] = wb_x(c.encoder_x_m, c.encoder_z_m);
  a.points["guide"] = guide;
  a.M = 0.5 * (a.M + a.M.transpose()).eval();
  a.K = 0.5 * (a.K + a.K.transpose()).eval();
  a.C = 0.5 * (a.C + a.C.transpose()).eval();
  return a;
}

// ---------------------------------------------------------------------------
// Modal transformation
namespace {

struct FlexibleModes {
  Eigen::VectorXd lambda;  // omega^2, ascending
  Eigen::MatrixXd phi;     // mass-normalised, M-orthogonal to the rigid mode
};

// Eigenproblem of (K, M) restricted to the M-orthogonal complement of the rigid
// vector r: basis Q2 of {v : (M r)^T v = 0} from a Householder QR of M r, then
// (Q2^T K Q2, Q2^T M Q2), which is positive definite when r spans the null
// space of K. No numerically tiny rigid eigenvalue is ever formed.
FlexibleModes flexible_modes(const AssembledMechanics& a) {
  const int n = static_cast<int>(a.M.rows());
  const Eigen::VectorXd mr = a.M * a.rigid;
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(mr);
  const Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(n, n);
  const Eigen::MatrixXd q2 = q.rightCols(n - 1);
  Eigen::MatrixXd kf = q2.transpose() * a.K * q2, mf = q2.transpose() * a.M * q2;
  kf = 0.5 * (kf + kf.transpose()).eval();
  mf = 0.5 * (mf + mf.transpose()).eval();
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(kf, mf);
  if (es.info() != Eigen::Success) throw std::runtime_error("mechanics: eigensolver failed");
  FlexibleModes f;
  f.lambda = es.eigenvalues();
  if (f.lambda.size() > 0 && !(f.lambda[0] > 0.0))
    throw std::runtime_error("mechanics: assembled model has a second mechanism (zero-stiffness mode)");
  f.phi = q2 * es.eigenvectors();
  return f;
}

const char* const kXPoints[] = {"motor", "encoder", "mirror", "payload", "guide"};

// The selection: ascending frequency, a mode whose X shape at any named point, times
// sqrt(total mass), exceeds participation_tol in magnitude.
std::vector<int> visible_modes(const AssembledMechanics& a, const FlexibleModes& f, const FlexibleMechanicsConfig& c) {
  const double sq = std::sqrt(c.moving_mass_kg());
  std::vector<int> out;
  for (int i = 0; i < f.lambda.size(); ++i) {
    double pmax = 0.0;
    for (const char* p : kXPoints) pmax = std::max(pmax, std::abs(a.points.at(p).dot(f.phi.col(i))) * sq);
    if (pmax > c.participation_tol) out.push_back(i);
  }
  return out;
}

}  // namespace

int max_flexible_modes(const FlexibleMechanicsConfig& c) {
  const AssembledMechanics a = assemble_flexible_mechanics(c, Reduction::kCraigBampton);
  return std::min(static_cast<int>(visible_modes(a, flexible_modes(a), c).size()), kMaxFlexibleModes);
}

std::vector<double> flexible_frequencies_hz(const FlexibleMechanicsConfig& c, Reduction r) {
  const FlexibleModes f = flexible_modes(assemble_flexible_mechanics(c, r));
  std::vector<double> hz;
  for (int i = 0; i < f.lambda.size(); ++i) hz.push_back(std::sqrt(f.lambda[i]) / (2.0 * fe::kPi));
  return hz;
}

ModalModel build_flexible_modal_model(const FlexibleMechanicsConfig& c) {
  const AssembledMechanics a = assemble_flexible_mechanics(c, Reduction::kCraigBampton);
  const FlexibleModes f = flexible_modes(a);
  const double m_total = c.moving_mass_kg();
  const double sq = std::sqrt(m_total);

  // Selection (visible_modes): the first c.modes of the modes visible at a named point.
  const std::vector<int> visible = visible_modes(a, f, c);  // every mode the selection would keep
  const int available = static_cast<int>(visible.size());
  const int top = std::min(available, kMaxFlexibleModes);
  if (c.modes > top) {
    throw RigError("mechanics.modes",
                   "out of range: " + std::to_string(c.modes) + " not in [0, " + std::to_string(top) + "]: the FE model has " +
                       std::to_string(available) + " flexible modes visible at a named point (participation above " +
                       "participation_tol = " + fmt(c.participation_tol) + ", of " + std::to_string(f.lambda.size()) +
                       " after the Craig-Bampton reduction) and the plant takes at most " +
                       std::to_string(kMaxFlexibleModes) + " (" + std::to_string(kMaxFlexibleModes + 1) +
                       " modes with the rigid one)");
  }
  const std::vector<int> keep(visible.begin(), visible.begin() + c.modes);
  const int nm = 1 + static_cast<int>(keep.size());
  const int n = static_cast<int>(a.M.rows());
  Eigen::MatrixXd phi(n, nm);
  phi.col(0) = a.rigid / sq;
  ModalModel m;
  m.omega_rad_s = Eigen::VectorXd::Zero(nm);
  for (int j = 1; j < nm; ++j) {
    phi.col(j) = f.phi.col(keep[j - 1]);
    m.omega_rad_s[j] = std::sqrt(f.lambda[keep[j - 1]]);
  }
  m.damping = phi.transpose() * a.C * phi;
  m.damping = 0.5 * (m.damping + m.damping.transpose()).eval();
  m.total_mass_kg = m_total;
  m.modal_mass_kg = Eigen::VectorXd::Zero(nm);
  for (const char* p : kXPoints) {
    Eigen::VectorXd s = (a.points.at(p) * phi).transpose();
    s[0] = 1.0 / sq;  // exact rigid-body shape
    m.shapes[p] = s;
  }
  for (int j = 0; j < nm; ++j) {
    double smax = 0.0;
    for (const char* p : kXPoints) smax = std::max(smax, std::abs(m.shapes[p][j]));
    m.modal_mass_kg[j] = j == 0 ? m_total : 1.0 / (smax * smax);
  }
  return m;
}

StrokeSchedule build_flexible_stroke_schedule(const FlexibleMechanicsConfig& c) {
  StrokeSchedule sched;
  if (c.stroke_positions == 0) return sched;
  validate_flexible_mechanics(c);
  // The reference: build_flexible_modal_model's selection, with its eigenvectors.
  const ModalModel ref_model = build_flexible_modal_model(c);
  const AssembledMechanics a0 = assemble_flexible_mechanics(c, Reduction::kCraigBampton);
  const FlexibleModes f0 = flexible_modes(a0);
  const int nm = static_cast<int>(ref_model.omega_rad_s.size());
  const double m_total = c.moving_mass_kg();
  const double sq = std::sqrt(m_total);
  // The table's coordinates (workbench and sliders) are the same functionals at
  // every position; the rail's are not. The match is a MAC weighted by the table's
  // mass block (the rail adds no mass there: the joints are massless).
  const auto table_part = [](const AssembledMechanics& a, const Eigen::VectorXd& v) {
    const int nw = a.workbench_coords, ns = a.slider_coords;
    Eigen::VectorXd t(nw + ns);
    t << v.head(nw), v.tail(ns);
    return t;
  };
  const auto table_mass = [](const AssembledMechanics& a) {
    const int nw = a.workbench_coords, ns = a.slider_coords, n = static_cast<int>(a.M.rows());
    Eigen::MatrixXd m = Eigen::MatrixXd::Zero(nw + ns, nw + ns);
    m.topLeftCorner(nw, nw) = a.M.topLeftCorner(nw, nw);
    m.bottomRightCorner(ns, ns) = a.M.bottomRightCorner(ns, ns);
    (void)n;
    return m;
  };
  const Eigen::MatrixXd mt = table_mass(a0);
  // reference eigenvectors of the kept modes, matched by frequency
  std::vector<Eigen::VectorXd> ref_t(static_cast<std::size_t>(nm));
  for (int j = 1; j < nm; ++j) {
    int best = -1;
    double err = 1e300;
    for (int i = 0; i < f0.lambda.size(); ++i) {
      const double e = std::abs(std::sqrt(f0.lambda[i]) - ref_model.omega_rad_s[j]);
      if (e < err) { err = e; best = i; }
    }
    ref_t[static_cast<std::size_t>(j)] = table_part(a0, f0.phi.col(best));
  }
  const int np = c.stroke_positions;
  for (int k = 0; k < np; ++k) {
    const double wx = c.stroke_from_m + (c.stroke_to_m - c.stroke_from_m) * k / (np - 1);
    FlexibleMechanicsConfig ck = c;
    ck.rail_workbench_x_m = wx;
    const AssembledMechanics a = assemble_flexible_mechanics(ck, Reduction::kCraigBampton);
    const FlexibleModes f = flexible_modes(a);
    const int n = static_cast<int>(a.M.rows());
    Eigen::MatrixXd phi(n, nm);
    phi.col(0) = a.rigid / sq;
    ModalModel m;
    m.omega_rad_s = Eigen::VectorXd::Zero(nm);
    std::vector<bool> used(static_cast<std::size_t>(f.lambda.size()), false);
    for (int j = 1; j < nm; ++j) {
      const Eigen::VectorXd& r = ref_t[static_cast<std::size_t>(j)];
      const double rr = r.dot(mt * r);
      int best = -1;
      double best_mac = -1.0, best_dot = 0.0;
      for (int i = 0; i < f.lambda.size(); ++i) {
        if (used[static_cast<std::size_t>(i)]) continue;
        const Eigen::VectorXd t = table_part(a, f.phi.col(i));
        const double d = r.dot(mt * t), tt = t.dot(mt * t);
        const double mac = tt > 0.0 ? d * d / (rr * tt) : 0.0;
        if (mac > best_mac) { best_mac = mac; best = i; best_dot = d; }
      }
      if (best < 0 || best_mac < 0.9)
        throw RigError("mechanics.stroke.positions",
                       "mode " + std::to_string(j) + " (" + fmt(ref_model.omega_rad_s[j] / (2.0 * fe::kPi)) +
                           " Hz) has no counterpart with the table's left end at rail x " + fmt(wx) +
                           " m (best MAC " + fmt(best_mac) +
                           " < 0.9): the modes change too much along the stroke for one modal state; "
                           "shorten the stroke or change the mode count");
      used[static_cast<std::size_t>(best)] = true;
      phi.col(j) = best_dot < 0.0 ? (-f.phi.col(best)).eval() : f.phi.col(best);
      m.omega_rad_s[j] = std::sqrt(f.lambda[best]);
    }
    m.damping = phi.transpose() * a.C * phi;
    m.damping = 0.5 * (m.damping + m.damping.transpose()).eval();
    m.total_mass_kg = m_total;
    m.modal_mass_kg = Eigen::VectorXd::Zero(nm);
    for (const char* p : kXPoints) {
      Eigen::VectorXd s = (a.points.at(p) * phi).transpose();
      s[0] = 1.0 / sq;
      m.shapes[p] = s;
    }
    for (int j = 0; j < nm; ++j) {
      double smax = 0.0;
      for (const char* p : kXPoints) smax = std::max(smax, std::abs(m.shapes[p][j]));
      m.modal_mass_kg[j] = j == 0 ? m_total : 1.0 / (smax * smax);
    }
    sched.x_m.push_back(wx - c.rail_workbench_x_m);
    sched.models.push_back(std::move(m));
  }
  return sched;
}

ModalModel build_rigid_modal_model(double mass_kg) {
  if (!(mass_kg > 0.0) || !std::isfinite(mass_kg)) throw RigError("", "rigid mechanics: mass must be positive and finite");
  ModalModel m;
  m.omega_rad_s = Eigen::VectorXd::Zero(1);
  m.damping = Eigen::MatrixXd::Zero(1, 1);
  m.total_mass_kg = mass_kg;
  m.modal_mass_kg = Eigen::VectorXd::Constant(1, mass_kg);
  for (const char* p : kXPoints) m.shapes[p] = Eigen::VectorXd::Constant(1, 1.0 / std::sqrt(mass_kg));
  return m;
}

std::vector<ModeInfo> mode_table(const ModalModel& m) {
  std::vector<ModeInfo> t;
  const double sq = std::sqrt(m.total_mass_kg);
  const auto shape = [&](const char* p, int i) {
    auto it = m.shapes.find(p);
    return it == m.shapes.end() ? 0.0 : it->second[i] * sq;
  };
  for (int i = 0; i < m.omega_rad_s.size(); ++i) {
    const double w = m.omega_rad_s[i];
    ModeInfo mi{};
    mi.freq_hz = w / (2.0 * fe::kPi);
    mi.damping_ratio = w > 0.0 ? m.damping(i, i) / (2.0 * w) : 0.0;
    mi.modal_mass_kg = i < m.modal_mass_kg.size() ? m.modal_mass_kg[i] : 0.0;
    mi.participation_encoder = shape("encoder", i);
    mi.participation_mirror = shape("mirror", i);
    t.push_back(mi);
  }
  return t;
}

}  // namespace feedrig::sim
