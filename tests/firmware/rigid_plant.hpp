// A rigid single-inertia test plant built from the paper's Table 2, discretised
// exactly (zero-order hold on the inverter voltage command) with Eigen's
// matrix exponential. States: inverter output voltage, current, speed, position.
#pragma once

#include <Eigen/Dense>
#include <cmath>
#include <unsupported/Eigen/MatrixFunctions>

#include "feedrig/fr_io.h"

namespace fwtest {

struct Table2 {
    double r_ohm = 7.5, l_h = 0.0385, kf_n_per_a = 94.9, m_kg = 14.9, ke_v_s_per_m = 0.2,
           tpwm_s = 0.1e-3;
};

class RigidPlant {
 public:
    using Mat4 = Eigen::Matrix4d;
    using Vec4 = Eigen::Vector4d;

    explicit RigidPlant(double dt_s, Table2 p = {}) {
        Eigen::Matrix<double, 5, 5> a = Eigen::Matrix<double, 5, 5>::Zero();
        a(0, 0) = -1.0 / p.tpwm_s;
        a(0, 4) = 1.0 / p.tpwm_s;
        a(1, 0) = 1.0 / p.l_h;
        a(1, 1) = -p.r_ohm / p.l_h;
        a(1, 2) = -p.ke_v_s_per_m / p.l_h;
        a(2, 1) = p.kf_n_per_a / p.m_kg;
        a(3, 2) = 1.0;
        const Eigen::Matrix<double, 5, 5> e = (a * dt_s).exp();
        ad_ = e.topLeftCorner<4, 4>();
        bd_ = e.topRightCorner<4, 1>();
    }

    fr_sensors_t sense() const {
        fr_sensors_t s{};
        s.tick = tick_;
        s.valid = 1;
        s.encoder_pos_m = x_(3);
        s.current_a = x_(1);
        s.aux_pos_m = x_(3);
        s.bus_voltage_v = HUGE_VAL;
        return s;
    }

    void step(const fr_actuation_t& a) {
        const double u = a.enable ? a.voltage_cmd_v : 0.0;
        x_ = ad_ * x_ + bd_ * u;
        if (!a.enable) {  // switches off: open winding
            x_(0) = 0.0;
            x_(1) = 0.0;
        }
        ++tick_;
    }

    double position_m() const { return x_(3); }
    double velocity_m_s() const { return x_(2); }
    double current_a() const { return x_(1); }
    void set_current_a(double i) { x_(1) = i; }
    uint32_t tick() const { return tick_; }
    const Mat4& ad() const { return ad_; }
    const Vec4& bd() const { return bd_; }

 private:
    Mat4 ad_;
    Vec4 bd_;
    Vec4 x_ = Vec4::Zero();
    uint32_t tick_ = 0;
};

}  // namespace fwtest
