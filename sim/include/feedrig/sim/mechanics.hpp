// feedrig mechanics builders: rigid body, and the built-in flexible model
// (planar FE workbench + guide rail, Craig-Bampton reduction, bushings)
// transformed to the modal form of modal_model.hpp. See docs/mechanics.md.
#pragma once

#include <Eigen/Dense>
#include <string>
#include <toml++/toml.h>
#include <vector>

#include "feedrig/sim/fe.hpp"
#include "feedrig/sim/modal_model.hpp"

namespace feedrig::sim {

// Every value of the built-in flexible model, SI units. The defaults are the
// shipped "paper-flexible" machine: moving mass mover + workbench + sliders =
// 3.98 + 9.72 + 2 * 0.60 = 14.9 kg (Actuators 2023, 12, 233).
// X positions on the workbench are measured from its left end; z offsets are
// heights above the workbench neutral axis (mid-height).
// The most flexible modes a FlexibleMechanicsConfig may keep: the plant takes at most
// kMaxModes (plant.hpp) modes, the rigid one included.
inline constexpr int kMaxFlexibleModes = 23;

struct FlexibleMechanicsConfig {
  // Workbench: aluminium plate 0.40 x 0.30 x 0.030 m (9.72 kg).
  fe::BeamBody workbench{0.40, 0.30, 0.030, 70e9, 2700.0, 20};
  int workbench_cb_modes = 8;  // fixed-interface modes kept by Craig-Bampton
  // Structural damping of each body: stiffness-proportional (Rayleigh beta)
  // C_body = beta K_body, zeta = pi f beta for a mode whose strain is in the
  // body. No mass-proportional term (it would drag the free body's rigid motion).
  double workbench_rayleigh_beta_s = 0.0;
  double rail_rayleigh_beta_s = 0.0;

  // Guide rail: the two 15 x 15 mm steel rails of the axis summed in the plane
  // (width 2 x 15 mm), 0.6 m long, bolted to the bed (bolt nodes clamped).
  fe::BeamBody rail{0.60, 0.030, 0.015, 210e9, 7850.0, 60};
  int rail_cb_modes = 6;
  std::vector<double> rail_bolt_x_m{0.03, 0.09, 0.15, 0.21, 0.27, 0.33, 0.39, 0.45, 0.51, 0.57};
  double rail_workbench_x_m = 0.10;  // rail X of the workbench's left end (axis position)

  // Sliders (carriages): one per X position, each the pair of carriages on the
  // two rails at that X, rigid, 2 DOF (X, Z).
  std::vector<double> slider_x_m{0.08, 0.32};
  double slider_mass_kg = 0.60;  // each

  // Linear-motor mover, bolted rigidly to the workbench at mover_x_m: lumped
  // mass (X and Z) and rotary inertia (about Y) on that node.
  double mover_mass_kg = 3.98;
  double mover_x_m = 0.20;
  double mover_inertia_kg_m2 = 0.0;
  // Height of the thrust line (the motor's air gap) above the workbench
  // neutral axis: the thrust and back-EMF act at (mover_x_m, mover_thrust_z_m),
  // so an offset thrust drives pitch (negative: below the neutral axis).
  double mover_thrust_z_m = 0.0;

  double payload_mass_kg = 0.0;  // rigid payload bolted on the workbench at payload_x_m
  double payload_x_m = 0.20;
  double payload_z_m = 0.0;            // its centre of gravity above the neutral axis
  double payload_inertia_kg_m2 = 0.0;  // its rotary inertia about Y through its centre of gravity

  double mirror_x_m = 0.40;   // interferometer mirror on the workbench end face
  double mirror_z_m = 0.050;  // above the neutral axis (Abbe offset)
  double encoder_x_m = 0.20;  // encoder read head
  double encoder_z_m = -0.030;

  // Guide slide joint (rail-slider), per slider. No stiffness along X.
  double guide_k_y_n_m = 4.2e9;  // lateral (Y): out of the X-Z plane, unused
  double guide_k_z_n_m = 3.4e9;
  double guide_c_x_n_s_m = 1900.0;
  double guide_c_y_n_s_m = 1900.0;  // out of plane, unused
  double guide_c_z_n_s_m = 10.0;

  // Workbench-slider joint, per slider, acting at the workbench's lower surface.
  double bench_k_normal_n_m = 2.76e6;    // Z
  double bench_k_parallel_n_m = 1.38e5;  // X
  double bench_c_normal_n_s_m = 138.0;
  double bench_c_parallel_n_s_m = 163.0;

  // Modal selection.
  int modes = 6;                    // flexible modes kept in the ModalModel
  double participation_tol = 1e-3;  // drop modes with max named-point participation below this

  // Limit tests: multiply every joint stiffness / both bodies' E.
  // [mechanics.stroke]: the model rebuilt at stroke_positions evenly spaced
  // table positions (rail X of the workbench's left end) from stroke_from_m to
  // stroke_to_m, the plant interpolating between them. 0 = off: one position,
  // rail_workbench_x_m (the paper rigs).
  int stroke_positions = 0;
  double stroke_from_m = 0.0;
  double stroke_to_m = 0.0;

  double joint_stiffness_scale = 1.0;
  double body_stiffness_scale = 1.0;

  // Mass of everything that moves along X: mover + workbench + sliders + payload.
  // Summed in long double so that the defaults give exactly the double 14.9
  // (and 14.9 + payload), not 14.899999999999999.
  double moving_mass_kg() const {
    const fe::BeamBody& w = workbench;
    const long double m = static_cast<long double>(mover_mass_kg) +
                          static_cast<long double>(w.density_kg_m3) * w.length_m * w.width_m * w.height_m +
                          static_cast<long double>(slider_mass_kg) * static_cast<long double>(slider_x_m.size()) +
                          static_cast<long double>(payload_mass_kg);
    return static_cast<double>(m);
  }
};

// Read a FlexibleMechanicsConfig from a TOML table holding only the flexible
// mechanics keys (layout in docs/mechanics.md). key_prefix is the dotted path
// of `t` in the rig file ("mechanics.flexible"), used in error keys. Missing
// keys take the defaults; an unknown key, a wrong type or a value out of range
// throws RigError naming the dotted key. The whole configuration is validated
// (validate_flexible_mechanics) before returning.
FlexibleMechanicsConfig parse_flexible_mechanics(const toml::table& t, const std::string& key_prefix);

// Throws RigError (key relative to key_prefix) if the configuration is not
// physical: non-positive lengths/masses/E/density, negative damping, 0 elements,
// points outside a body, fewer than two distinct sliders, no bolt, ...
void validate_flexible_mechanics(const FlexibleMechanicsConfig& c, const std::string& key_prefix = "");

// The built-in flexible model (validated first). Keeps the first c.modes flexible
// modes visible at a named point; RigError("mechanics.modes") naming the range when
// c.modes exceeds max_flexible_modes(c).
ModalModel build_flexible_modal_model(const FlexibleMechanicsConfig& c);

// The largest `modes` c takes: the modes of its FE model visible at a named point
// (participation above participation_tol), at most kMaxFlexibleModes.
int max_flexible_modes(const FlexibleMechanicsConfig& c);

// One mode, omega 0, zero damping, every point shape 1/sqrt(mass_kg).
ModalModel build_rigid_modal_model(double mass_kg);

// The stroke schedule of c (empty when c.stroke_positions == 0): the model at
// each grid position with the modes of build_flexible_modal_model(c) (the
// reference, at rail_workbench_x_m) matched by MAC on the table's coordinates
// (workbench and sliders, the same at every position) and signed alike. Throws
// RigError("mechanics.stroke.positions") when a reference mode has no
// counterpart with MAC >= 0.9 at some position.
StrokeSchedule build_flexible_stroke_schedule(const FlexibleMechanicsConfig& c);

// ---- Lower level, for tests and diagnostics --------------------------------

enum class Reduction { kCraigBampton, kFull };

// The assembled second-order model M q'' + C q' + K q = B f (before the modal
// transformation). Coordinates: [workbench (reduced), rail (reduced), sliders].
struct AssembledMechanics {
  Eigen::MatrixXd M, C, K;
  Eigen::VectorXd rigid;  // the rigid X translation (1 on every moving X DOF)
  int workbench_coords = 0;  // coordinates [0, workbench_coords): the workbench's (reduced)
  int slider_coords = 0;     // the last slider_coords coordinates: the sliders' (X, Z)
  std::map<std::string, Eigen::RowVectorXd> points;  // X displacement = points[p] * q
};
AssembledMechanics assemble_flexible_mechanics(const FlexibleMechanicsConfig& c, Reduction r);

// Flexible (non-rigid) natural frequencies [Hz] of the assembled model, all of
// them, ascending, without participation filtering.
std::vector<double> flexible_frequencies_hz(const FlexibleMechanicsConfig& c, Reduction r);

// Craig-Bampton reduction of one body. boundary: DOFs kept physically (first,
// in that order); clamped: DOFs removed; the other DOFs are interior and are
// represented by constraint modes plus the n_modes lowest fixed-interface
// modes (n_modes < 0: no reduction, interior DOFs kept physically).
struct ReducedBody {
  Eigen::MatrixXd K, M;
  Eigen::MatrixXd T;             // body DOFs x reduced coordinates (clamped rows zero)
  std::vector<int> boundary;     // body DOF of reduced coordinate i < boundary.size()
  std::vector<int> coord_dof;    // body DOF of each reduced coordinate, or -1 (modal)
};
ReducedBody craig_bampton(const Eigen::MatrixXd& K, const Eigen::MatrixXd& M,
                          const std::vector<int>& boundary, const std::vector<int>& clamped,
                          int n_modes);

// Per-mode summary. participation_p = shapes[p][i] * sqrt(total_mass_kg)
// (the rigid mode reads exactly 1 at every point); damping_ratio =
// damping(i,i) / (2 omega_i), 0 for the rigid mode.
struct ModeInfo {
  double freq_hz;
  double damping_ratio;
  double modal_mass_kg;
  double participation_encoder;
  double participation_mirror;
};
std::vector<ModeInfo> mode_table(const ModalModel& m);

}  // namespace feedrig::sim
