// feedrig plant: the time-domain model of the feed axis that the firmware drives
// once per tick through fr_sensors_t / fr_actuation_t (transport/include/feedrig/fr_io.h).
//
// Model (all along X; modal coordinates q of a mass-normalised ModalModel):
//   q''      = -D q' - Omega^2 q - c_v phi_g (phi_g . q')
//              + phi_motor (K_F i + F_ripple) + phi_guide F_coulomb + phi_payload F_ext
//   L di/dt  = u_inv - R i - K_e (phi_motor . q')
//   T du_inv/dt = u_in - u_inv                      (T = power_stage.lag_s; T = 0: u_inv = u_in)
//   u_in     = clamp(voltage_cmd_v, -V_bus, V_bus) + u_deadtime
// The linear part (including viscous friction c_v at the guide) is discretised
// exactly by zero-order hold (matrix exponential, see zoh.hpp) once, at
// construction. The nonlinear terms are inputs held over the tick and computed
// at its start:
//   * bus clamp of the command to +-V_bus (V_bus = +inf: ideal, no clamp);
//     a NaN command is treated as 0 V;
//   * dead time: u_deadtime = -V_bus * t_dead * f_sw * sat(i / i_band), i.e. the
//     classical average dead-time error, linear inside the current band i_band
//     (power_stage.dead_time_band_a) so it does not chatter at zero current;
//   * thrust/detent ripple F_ripple = A sin(2 pi x_motor / pole_pitch + phase)
//     from the motor position at the tick start (independent of current, so
//     it also acts with the stage disabled, as detent force does);
//   * friction.model = kLuGre instead: the LuGre force
//       F_f = sigma0 z + sigma1 z' ,  z' = v - sigma0 |v| z / g(v),
//       g(v) = F_c + (F_s - F_c) exp(-(v / v_s)^2)
//     at the guide point (sigma2 v is the viscous part, inside the exact ZOH);
//     integrated per tick along the guide's path (z relaxes exponentially in
//     the distance travelled, exact for a constant g) with the held force
//     solved implicitly: it is the mean of sigma0 z over the tick (trapezoid)
//     plus sigma1 (z_end - z_start) / dt, with z_end depending on the guide
//     position at the tick end, which itself depends on the held force (an
//     affine map from the ZOH matrices). The scalar equation is monotone (one
//     root), solved by safeguarded Newton to round-off. See docs/mechanics.md.
//   * Coulomb friction at the guide point, regularised as a discrete-time
//     Karnopp stick: the held friction force is the one that would bring the
//     guide velocity to exactly zero at the end of the tick, saturated at
//     +-F_c. So the slide sticks when the other forces are within +-F_c
//     (static = kinetic friction), slides with -F_c sign(v) otherwise, stops
//     in the tick where it would cross zero speed, and never chatters.
// enable == 0 means all inverter switches off: the winding is open, the current
// and the inverter output are forced to 0 at the tick start and stay 0 (a second
// ZOH discretisation of the mechanics-only system is used). Energy returned to
// the bus through the free-wheeling diodes while the current decays is not
// modelled (the current drops to 0 within the tick).
// fr_actuation_t.duty is not used: the plant applies voltage_cmd_v.
//
// Per tick (sense + step) nothing is allocated: all matrices have a fixed
// maximum size (kMaxModes modes).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "feedrig/fr_io.h"
#include "feedrig/sim/modal_model.hpp"

namespace feedrig::sim {

inline constexpr int kMaxModes = 24;
inline constexpr int kMaxStates = 2 * kMaxModes + 2;  // q, q', i, u_inv
inline constexpr int kNumInputs = 4;                  // u_in, F_ext, F_ripple, F_coulomb

using StateVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxStates, 1>;
using StateMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxStates, kMaxStates>;
using InputMatrix = Eigen::Matrix<double, Eigen::Dynamic, kNumInputs, 0, kMaxStates, kNumInputs>;
using InputVector = Eigen::Matrix<double, kNumInputs, 1>;
using ModeVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxModes, 1>;

namespace detail {
// Packed [ad bd] for the per-tick kernel: column-major, leading dimension and
// column count rounded up to multiples of 4 and zero padded.
inline constexpr int round4(int v) { return (v + 3) / 4 * 4; }
inline constexpr int kPackLd = round4(kMaxStates);
inline constexpr int kPackCols = round4(kMaxStates + kNumInputs);
struct alignas(64) PackedSystem {
  std::array<double, kPackLd * kPackCols> m{};
};
// The per-tick update x_next = [ad bd] [x; u] for one mode count (plant.cpp).
using StepKernel = void (*)(const double* packed, const double* x, const double* u, double* x_next);
// The kernel for n_modes (1..kMaxModes, else nullptr): voltage_only reads u[0]
// alone and returns bit for bit what the full kernel returns when u[1..3] are 0.
StepKernel kernel_for(int n_modes, bool voltage_only);
// One stroke position's discrete systems and shapes (PlantConfig::stroke).
struct alignas(64) StrokeSegment {
  PackedSystem on, off;
  StateVector b3_on, b3_off;  // the Bd column of the guide force
  ModeVector motor, guide, encoder, mirror, omega2;
};
}  // namespace detail

struct MotorConfig {
  double resistance_ohm = 7.5;             // R_a, > 0
  double inductance_h = 0.0385;            // L_a, > 0
  double thrust_constant_n_per_a = 94.9;   // K_F, > 0
  double back_emf_v_s_per_m = 0.2;         // K_e, >= 0
  double ripple_amplitude_n = 0.0;         // detent/thrust ripple amplitude, >= 0 (0 = off)
  double pole_pitch_m = 0.0;               // ripple spatial period, > 0 when ripple is on
  double ripple_phase_rad = 0.0;           // ripple phase at x_motor = 0
  // Thrust ripple that scales with the current: + k_r i sin(2 pi x / pole_pitch + phase) [N/A]
  double ripple_per_a_n_per_a = 0.0;       // >= 0 (0 = off); needs pole_pitch_m
  // Electrical power = power_factor * u * i: 1 for the paper's single-equivalent
  // winding; 1.5 for a three-phase motor in amplitude-invariant dq (u, i phase
  // peak), where a consistent motor has K_F = 1.5 K_e (see sim/rigs/README.md).
  double power_factor = 1.0;
};

struct PowerStageConfig {
  double lag_s = 1e-4;                     // T_PWM, first-order inverter lag, >= 0 (0 = none)
  double bus_voltage_v = std::numeric_limits<double>::infinity();  // > 0, +inf = ideal
  double dead_time_s = 0.0;                // >= 0 (0 = off); needs a finite bus
  double switching_hz = 10000.0;           // PWM frequency for the dead-time error, > 0
  double dead_time_band_a = 0.1;           // current band of the dead-time sign, > 0
  // The largest winding voltage the modulation gets from the bus, per volt of
  // bus: 1 (the paper's clamp to +-V_bus), 1/sqrt(3) (SVPWM, phase peak),
  // 1/2 (sine PWM, phase peak). The command is clamped to +-factor V_bus.
  double modulation_factor = 1.0;          // (0, 1]
};

// Phase-current sensing (fr_sensors_t.current_a).
struct CurrentSensorConfig {
  double noise_sigma_a = 0.0;              // >= 0, white Gaussian, 0 = off (own stream, seeded from the plant seed)
  double resolution_a = 0.0;               // >= 0, ADC LSB, 0 = ideal
  std::uint32_t latency_ticks = 0;         // [0, kMaxLatencyTicks]: the reading is this many ticks old
};
inline constexpr std::uint32_t kMaxLatencyTicks = 15;

enum class FrictionModel {
  kCoulomb,  // discrete-time Karnopp stick + viscous (the default; no pre-rolling)
  kLuGre,    // LuGre (Canudas de Wit et al. 1995): pre-rolling spring/damper giving way to sliding
};

struct FrictionConfig {
  FrictionModel model = FrictionModel::kCoulomb;
  double coulomb_n = 0.0;                  // F_c at the "guide" point, >= 0 (LuGre: > 0)
  double viscous_n_s_per_m = 0.0;          // c_v (LuGre sigma_2) at the "guide" point, >= 0
  // LuGre only (ignored by kCoulomb):
  double static_n = 0.0;                   // F_s >= F_c (break-away); 0 = F_c (no Stribeck)
  double stribeck_velocity_m_s = 1e-3;     // v_s > 0
  double stiffness_n_per_m = 0.0;          // sigma_0 > 0, pre-rolling (bristle) stiffness
  double damping_n_s_per_m = 0.0;          // sigma_1 >= 0, pre-rolling (bristle) damping
};

struct EncoderConfig {
  double resolution_m = 0.0;               // >= 0, 0 = ideal (no quantisation)
  std::uint32_t latency_ticks = 0;         // [0, kMaxLatencyTicks]: the reading is this many ticks old
  std::string point = "encoder";           // ModalModel point the scale reads
};

struct InterferometerConfig {
  double resolution_m = 0.0;               // >= 0, 0 = ideal
  double noise_sigma_m = 0.0;              // >= 0, white Gaussian, 0 = off
  std::uint64_t seed = 0;                  // noise seed (reset(seed) overrides)
  std::uint32_t divider = 1;               // >= 1: new reading every `divider` ticks, held between
  std::string point = "mirror";            // ModalModel point of the mirror
};

struct PlantConfig {
  double tick_s = 1.0 / 20000.0;           // > 0
  MotorConfig motor;
  PowerStageConfig power_stage;
  FrictionConfig friction;
  EncoderConfig encoder;
  InterferometerConfig interferometer;
  CurrentSensorConfig current_sensor;
  ModalModel mechanics;                    // 1..kMaxModes modes, points motor/guide/payload + sensors
  // Mechanics at the table's position: empty = `mechanics` everywhere (bit for bit
  // the plant of before); else the models along the stroke, aligned with
  // `mechanics` (same size and points), blended by the rigid displacement.
  StrokeSchedule stroke;
};

// Portable pseudo-random source for sensor noise: xoshiro256** seeded through
// splitmix64, normal deviates by Marsaglia's polar method on 53-bit uniforms in
// [-1, 1). Only +, *, /, sqrt (IEEE exact) and std::log enter, so a sequence is
// reproducible bit for bit wherever std::log is correctly rounded (glibc).
class NoiseSource {
 public:
  explicit NoiseSource(std::uint64_t seed = 0) { seed_with(seed); }
  void seed_with(std::uint64_t seed);
  std::uint64_t next_u64();
  double uniform_pm1();  // [-1, 1)
  double normal();       // N(0, 1)

 private:
  std::uint64_t s_[4] = {0, 0, 0, 0};
  double spare_ = 0.0;
  bool has_spare_ = false;
};

class Plant {
 public:
  // Throws std::invalid_argument when the configuration is out of range or the
  // ModalModel lacks a required point or has 0 or more than kMaxModes modes.
  explicit Plant(const PlantConfig& config);

  // Sensors at the current tick (valid = 1). Inline: called once per tick.
  fr_sensors_t sense() const {
    fr_sensors_t s{};
    s.tick = static_cast<std::uint32_t>(tick_);
    s.valid = 1;
    if (hist_on_) {  // latency or current sensing configured
      s.encoder_pos_m = quantise(enc_hist_[(hist_pos_ + kHist - enc_delay_) % kHist], enc_res_);
      s.current_a = cur_sensed_ ? cur_hist_[(hist_pos_ + kHist - cur_delay_) % kHist] : x_[2 * n_];
    } else {
      s.encoder_pos_m = quantise(encoder_raw_m_, enc_res_);
      s.current_a = x_[2 * n_];
    }
    s.aux_pos_m = aux_;
    s.bus_voltage_v = vbus_;
    return s;
  }
  // Advance one tick holding `a` (zero-order hold), then tick += 1.
  // (gnu::hot: placed with the firmware's tick, see LinkedRig::run_ticks)
  [[gnu::hot]] void step(const fr_actuation_t& a);
  // External (cutting) force along X at the "payload" point [N], held until changed.
  void set_external_force_n(double f) { f_ext_ = f; }
  double external_force_n() const { return f_ext_; }
  // Back to rest at x = 0, tick 0, no external force; reseeds the interferometer noise.
  void reset(std::uint64_t seed);

  // --- truth, for tests and logging -------------------------------------
  std::uint64_t tick() const { return tick_; }
  double tick_s() const { return dt_; }
  int n_modes() const { return n_; }
  int n_states() const { return nx_; }
  double position_m(const std::string& point) const;    // throws std::out_of_range
  double velocity_m_s(const std::string& point) const;  // throws std::out_of_range
  double motor_position_m() const { return phi_motor_.dot(x_.head(n_)); }
  double motor_velocity_m_s() const { return phi_motor_.dot(x_.segment(n_, n_)); }
  double current_a() const { return x_[2 * n_]; }
  double inverter_voltage_v() const { return x_[2 * n_ + 1]; }
  // Electrical power into the winding, power_factor * u_inv * i [W], and its copper loss [W].
  double electrical_power_w() const { return cfg_.motor.power_factor * x_[2 * n_ + 1] * x_[2 * n_]; }
  double copper_loss_w() const { return cfg_.motor.power_factor * cfg_.motor.resistance_ohm * x_[2 * n_] * x_[2 * n_]; }
  // Magnetic energy of the winding, power_factor * L i^2 / 2 [J].
  double magnetic_energy_j() const {
    return 0.5 * cfg_.motor.power_factor * cfg_.motor.inductance_h * x_[2 * n_] * x_[2 * n_];
  }
  // Kinetic + strain energy of the mechanics [J] (mass-normalised modes).
  double mechanical_energy_j() const;
  // Friction force applied over the last step at the guide [N] (Coulomb or LuGre
  // part, as the force on the mechanics: opposing the motion is negative).
  double last_coulomb_force_n() const { return last_coulomb_n_; }
  // LuGre bristle deflection z [m] (0 for the Coulomb model).
  double friction_state_m() const { return lugre_z_; }
  // Newton iterations of the last LuGre solve (0 for the Coulomb model).
  int last_friction_iterations() const { return lugre_iters_; }
  // Number of step() calls whose actuation.tick did not equal tick().
  std::uint64_t tick_mismatches() const { return tick_mismatches_; }

  // State x = [q (n), q' (n), i, u_inv]; set_state() is for tests.
  const StateVector& state() const { return x_; }
  void set_state(const StateVector& x);

  // Discrete matrices: x[k+1] = ad x[k] + bd [u_in, F_ext, F_ripple, F_coulomb]^T.
  // enabled: switching power stage; open: winding open (enable == 0).
  const StateMatrix& ad_enabled() const { return ad_on_; }
  const InputMatrix& bd_enabled() const { return bd_on_; }
  const StateMatrix& ad_open() const { return ad_off_; }
  const InputMatrix& bd_open() const { return bd_off_; }

  const PlantConfig& config() const { return cfg_; }
  // Stroke schedule: the segment index and blend weight in force (0, 0 without one).
  int stroke_segment() const { return seg_j_; }
  double stroke_weight() const { return seg_a_; }

 private:
  void step_scheduled(const fr_actuation_t& a);
  InputVector drive_input(const fr_actuation_t& a);
  void locate_on_stroke();
  ModeVector shape_here(const std::string& point) const;  // the point's shape at the table's position  // seg_j_, seg_a_ and the blended shapes at the current x_
  std::vector<detail::StrokeSegment> segs_;
  double seg_x0_ = 0.0, seg_inv_h_ = 0.0;
  int seg_j_ = 0;
  double seg_a_ = 0.0;
  alignas(32) StateVector xs_a_, xs_b_;  // scratch of the two kernels
  void sample_interferometer();
  // x rounded to the nearest multiple of res (res = 0: x).
  static double quantise(double x, double res) { return res > 0.0 ? std::round(x / res) * res : x; }

  PlantConfig cfg_;
  int n_ = 0;
  int nx_ = 0;
  double dt_ = 0.0;

  StateMatrix ad_on_, ad_off_;
  InputMatrix bd_on_, bd_off_;
  detail::PackedSystem pk_on_, pk_off_;
  int ld_ = 0;     // packed leading dimension, round4(nx)
  int ncols_ = 0;  // packed columns, round4(nx + kNumInputs)
  detail::StepKernel kernel_v_ = nullptr;    // unrolled for n_ modes, voltage input only
  detail::StepKernel kernel_all_ = nullptr;  // unrolled for n_ modes, all inputs
  // Guide velocity at the end of a tick = cv_ad . x + cv_bd . u (per system).
  StateVector cv_ad_on_, cv_ad_off_;
  InputVector cv_bd_on_, cv_bd_off_;
  // Guide position at the end of a tick = cx_ad . x + cx_bd . u (LuGre).
  StateVector cx_ad_on_, cx_ad_off_;
  InputVector cx_bd_on_, cx_bd_off_;
  ModeVector phi_guide_;
  // LuGre parameters and state
  bool lugre_ = false;
  double lg_fc_ = 0.0, lg_fs_ = 0.0, lg_vs_ = 1.0, lg_s0_ = 0.0, lg_s1_ = 0.0;
  double lugre_z_ = 0.0;
  int lugre_iters_ = 0;
  // The held LuGre force for the tick: solves F = G(x_end(F)) (see plant.cpp).
  double lugre_force(double x_start, double v_start, double x_free, double bx);

  ModeVector phi_motor_, phi_encoder_, phi_mirror_;
  std::map<std::string, ModeVector> shapes_;
  ModeVector omega2_;

  double vbus_ = 0.0;
  double dead_time_gain_v_ = 0.0;  // V_bus * t_dead * f_sw
  double dead_time_band_a_ = 0.1;
  double ripple_a_ = 0.0;
  double ripple_k_ = 0.0;  // 2 pi / pole pitch
  double ripple_phase_ = 0.0;
  double coulomb_n_ = 0.0;
  bool no_lag_ = false;
  double enc_res_ = 0.0;
  double ifm_res_ = 0.0;
  double ifm_sigma_ = 0.0;
  std::uint32_t ifm_div_ = 1;
  std::uint32_t ifm_countdown_ = 1;  // ticks to the next interferometer reading

  // 32-byte aligned for the kernel's whole-vector loads and stores (Eigen's own
  // alignment is 16 in a build without AVX); the storage is the object's start
  alignas(32) StateVector x_;
  std::uint64_t tick_ = 0;
  double f_ext_ = 0.0;
  double aux_ = 0.0;
  double encoder_raw_m_ = 0.0;  // phi_encoder . q of x_, before quantisation
  // sensor latency and current sensing: the last kHist raw readings (ring)
  static constexpr std::uint32_t kHist = kMaxLatencyTicks + 1;
  std::array<double, kHist> enc_hist_{};
  std::array<double, kHist> cur_hist_{};
  std::uint32_t hist_pos_ = 0;  // index of the newest entry
  std::uint32_t enc_delay_ = 0, cur_delay_ = 0;
  bool cur_sensed_ = false;     // current noise, quantisation or latency on
  bool hist_on_ = false;        // enc_delay_ > 0 || cur_sensed_
  bool ripple_on_ = false;      // detent or current ripple on
  bool force_inputs_ = false;   // ripple or friction: the force inputs are computed
  double cur_sigma_ = 0.0, cur_res_ = 0.0;
  double ripple_kr_ = 0.0;      // thrust ripple per ampere
  double u_max_v_ = 0.0;        // modulation_factor * V_bus
  NoiseSource cur_noise_;
  void record_sensors();
  double last_coulomb_n_ = 0.0;
  std::uint64_t tick_mismatches_ = 0;
  NoiseSource noise_;
};

}  // namespace feedrig::sim
