// feedrig: the modes of the damped mechanics. The modal model's damping
// matrix D = Phi^T C Phi is in general not diagonal (the guides' and joints'
// dampers are far from proportional), so D_ii / (2 omega_i) of the undamped
// modes is not a damping ratio of the system. The complex modes here are the
// eigenvalues of the damped state matrix the plant integrates,
//   A = [0 I; -(Omega^2 + k_g phi_g phi_g^T)  -(D + c_g phi_g phi_g^T)],
// with the guide's linear friction terms at the "guide" point (c_g: viscous
// friction; for a LuGre guide linearised in pre-rolling also sigma1, and
// k_g = sigma0). See docs/mechanics.md.
#pragma once

#include <Eigen/Dense>
#include <string>
#include <vector>

#include "feedrig/sim/modal_model.hpp"

namespace feedrig::sim {

// Linear terms acting along X at the "guide" point, to ground.
struct GuideLinearisation {
  double stiffness_n_per_m = 0.0;
  double damping_n_s_per_m = 0.0;
};

// The 2n x 2n first-order state matrix of the modal model (state [q; q']).
Eigen::MatrixXd damped_state_matrix(const ModalModel& m, const GuideLinearisation& g = {});

enum class PoleKind {
  kRigid,        // eigenvalue 0 (|lambda| below the tolerance): free rigid-body motion
  kOscillatory,  // a complex pair sigma +- j omega_d (listed once, omega_d > 0)
  kReal,         // a real negative eigenvalue: an over-damped motion, no frequency
};

struct ComplexMode {
  PoleKind kind;
  double real_1_s;           // Re lambda (< 0: decaying)
  double imag_rad_s;         // Im lambda >= 0 (0 for rigid and real poles)
  double damped_hz;          // omega_d / 2 pi (0 unless oscillatory)
  double natural_hz;         // |lambda| / 2 pi (oscillatory), 0 otherwise
  double damping_ratio;      // -Re lambda / |lambda| (oscillatory only; NaN otherwise)
  double time_constant_s;    // -1 / Re lambda (real poles only; NaN otherwise)
  int multiplicity;          // rigid: how many zero eigenvalues (2: free, 1: viscously held); else 1
};

// The eigenvalues of damped_state_matrix(m, g), as modes, sorted by |lambda|;
// each complex pair once, the zero eigenvalues as one rigid entry. Eigenvalues
// with |lambda| <= 1e-6 * max |lambda| are zero (a double zero of a free rigid
// body is perturbed by ~sqrt(eps |A|) in floating point); |Im| <= 1e-9 |lambda|
// counts as real.
std::vector<ComplexMode> complex_modes(const ModalModel& m, const GuideLinearisation& g = {});

const char* pole_kind_name(PoleKind k);

}  // namespace feedrig::sim
