#include "prix/eval/simulation.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "prix/core/error.h"

namespace prix::eval {
namespace {
constexpr double kPi = M_PI;
constexpr double kWheelBase = scene::EgoVehicle::kWheelBase;

// scipy interp1d (linear) with a left-sided bracket search on sorted abscissae.
size_t left_index(const std::vector<double>& xs, double x) {
  size_t i = std::lower_bound(xs.begin(), xs.end(), x) - xs.begin();
  if (i < 1) i = 1;
  if (i > xs.size() - 1) i = xs.size() - 1;
  return i;
}
inline double lerp_sp(double xlo, double xhi, double ylo, double yhi, double x) {
  double slope = (yhi - ylo) / (xhi - xlo);
  return slope * (x - xlo) + ylo;
}

// Solve the SPD system M z = b (n x n, row-major) by Cholesky.
void cholesky_solve(std::vector<double>& M, std::vector<double>& b, int n) {
  for (int j = 0; j < n; ++j) {
    double s = M[j * n + j];
    for (int k = 0; k < j; ++k) s -= M[j * n + k] * M[j * n + k];
    if (!(s > 0)) throw Error("LQR profile fit: matrix not positive definite");
    double d = std::sqrt(s);
    M[j * n + j] = d;
    for (int i = j + 1; i < n; ++i) {
      double t = M[i * n + j];
      for (int k = 0; k < j; ++k) t -= M[i * n + k] * M[j * n + k];
      M[i * n + j] = t / d;
    }
  }
  for (int i = 0; i < n; ++i) {
    double t = b[i];
    for (int k = 0; k < i; ++k) t -= M[i * n + k] * b[k];
    b[i] = t / M[i * n + i];
  }
  for (int i = n - 1; i >= 0; --i) {
    double t = b[i];
    for (int k = i + 1; k < n; ++k) t -= M[k * n + i] * b[k];
    b[i] = t / M[i * n + i];
  }
}

// Normal equations shared by both fits. Row i of the design holds dt in column 0 and dt^2 in
// columns 1..i (an initial value plus integrated rates), weighted by w_i with right-hand side q_i,
// so (A^T A)[a][b] and (A^T y)[a] are suffix sums over i >= max(a, b) of the per-row products:
// O(M^2) instead of O(M^3).
void integrator_normal_equations(const std::vector<double>& w, const std::vector<double>& q, double dt,
                                 std::vector<double>& AtA, std::vector<double>& Aty) {
  const int M = (int)w.size(), n = M;
  AtA.assign(n * n, 0.0);
  Aty.assign(n, 0.0);
  std::vector<double> W(M + 1, 0.0), Qs(M + 1, 0.0);
  for (int i = M - 1; i >= 0; --i) {
    W[i] = W[i + 1] + w[i];
    Qs[i] = Qs[i + 1] + q[i];
  }
  const double d1 = dt, d2 = dt * dt;
  AtA[0] = d1 * d1 * W[0];
  Aty[0] = d1 * Qs[0];
  for (int a = 1; a < n; ++a) {
    AtA[a] = AtA[a * n] = d1 * d2 * W[a];
    Aty[a] = d2 * Qs[a];
    for (int b2 = a; b2 < n; ++b2) AtA[a * n + b2] = AtA[b2 * n + a] = d2 * d2 * W[b2];
  }
}

// The profile a solution describes: x_0, then x_0 plus the integrated rates.
std::vector<double> integrate_profile(const std::vector<double>& sol, double dt) {
  std::vector<double> out(sol.size(), 0.0);
  double run = 0.0;
  out[0] = sol[0];
  for (size_t i = 1; i < sol.size(); ++i) {
    run += sol[i] * dt;
    out[i] = sol[0] + run;
  }
  return out;
}

// Velocity and curvature profiles of the reference (batch_lqr_utils), M = 40 displacements.
void fit_profiles(const std::vector<TimedPose>& ref, std::vector<double>& vel, std::vector<double>& curv) {
  const int M = kSimSteps;
  const int n = M;  // unknowns: v0 + M-1 accelerations
  const double dt = kDt;
  std::vector<double> dx(M), dy(M), dh(M), h(M);
  for (int i = 0; i < M; ++i) {
    dx[i] = ref[i + 1].x - ref[i].x;
    dy[i] = ref[i + 1].y - ref[i].y;
    dh[i] = geom::wrap_angle(ref[i + 1].heading - ref[i].heading);
    h[i] = ref[i].heading;
  }
  // Velocity fit: row pair i (dx and dy) scales the design by c = cos h_i and sin h_i.
  std::vector<double> AtA, Aty;
  {
    std::vector<double> w(M), q(M);  // w_i = cos^2 + sin^2, q_i = cos*dx + sin*dy
    for (int i = 0; i < M; ++i) {
      double c = std::cos(h[i]), sn = std::sin(h[i]);
      w[i] = c * c + sn * sn;
      q[i] = c * dx[i] + sn * dy[i];
    }
    integrator_normal_equations(w, q, dt, AtA, Aty);
  }
  // "Jerk" penalty lambda * R^T R. batch_lqr_utils builds its banded difference matrix with two
  // overlapping slice assignments (cols 1: = I, then cols :-1 = -I), so every row keeps only its
  // -1 except the last, which keeps its +1 too: R[r][r+1] = -1 (r = 0..M-3), R[M-3][M-1] = +1.
  // The penalty is therefore sum a_j^2 (j < M-3) + (a_{M-2} - a_{M-3})^2, not a true jerk
  // penalty (QUIRK, reproduced: NAVSIM's golden states follow it).
  const double lam = 1e-4;
  for (int r = 0; r < M - 2; ++r) AtA[(r + 1) * n + (r + 1)] += lam;
  {
    int a = M - 2, b = M - 1;  // last row: -1 at column M-2, +1 at column M-1
    AtA[b * n + b] += lam;
    AtA[a * n + b] -= lam;
    AtA[b * n + a] -= lam;
  }
  cholesky_solve(AtA, Aty, n);
  vel = integrate_profile(Aty, dt);
  // Curvature fit: row i scales the design by v_i (w_i = v_i^2, q_i = v_i * dh_i).
  std::vector<double> BtB, Bty;
  {
    std::vector<double> w(M), q(M);
    for (int i = 0; i < M; ++i) {
      w[i] = vel[i] * vel[i];
      q[i] = vel[i] * dh[i];
    }
    integrator_normal_equations(w, q, dt, BtB, Bty);
  }
  BtB[0] += 1e-10;
  for (int a = 1; a < n; ++a) BtB[a * n + a] += 1e-2;
  cholesky_solve(BtB, Bty, n);
  curv = integrate_profile(Bty, dt);
}
}  // namespace

double principal_value(double a) {
  double r = std::fmod(a + kPi, 2.0 * kPi);
  if (r != 0 && r < 0) r += 2.0 * kPi;
  return r - kPi;
}

void np_unwrap(std::vector<double>& a) {
  if (a.size() < 2) return;
  const double period = 2.0 * kPi, half = kPi;
  double correction = 0.0;
  std::vector<double> orig = a;
  for (size_t i = 1; i < a.size(); ++i) {
    double dd = orig[i] - orig[i - 1];
    // ddmod = mod(dd + pi, 2pi) - pi, with numpy mod semantics
    double m = std::fmod(dd + half, period);
    if (m != 0 && m < 0) m += period;
    double ddmod = m - half;
    if (ddmod == -half && dd > 0) ddmod = half;
    double ph = ddmod - dd;
    if (std::fabs(dd) < half) ph = 0.0;
    correction += ph;
    a[i] = orig[i] + correction;
  }
}

SimState initial_sim_state(const scene::EgoState& ego) {
  SimState s;
  s.x = ego.rear_axle.x;
  s.y = ego.rear_axle.y;
  s.heading = ego.rear_axle.heading;
  s.vx = static_cast<double>(static_cast<float>(ego.vx));
  s.vy = static_cast<double>(static_cast<float>(ego.vy));
  s.ax = static_cast<double>(static_cast<float>(ego.ax));
  s.ay = static_cast<double>(static_cast<float>(ego.ay));
  return s;
}

namespace {
std::vector<TimedPose> sample_knots(const std::vector<TimedPose>& knots, int64_t t0_us) {
  std::vector<double> xs(knots.size());
  std::vector<double> hs(knots.size());
  for (size_t i = 0; i < knots.size(); ++i) {
    xs[i] = static_cast<double>(knots[i].time_us);
    hs[i] = knots[i].heading;
  }
  np_unwrap(hs);
  const double T0 = static_cast<double>(t0_us) / 1e6;
  std::vector<TimedPose> out(kNumStates);
  for (int i = 0; i < kNumStates; ++i) {
    double s = static_cast<double>(i) * 0.1 + T0;
    int64_t us = static_cast<int64_t>(s * 1e6);
    us = std::clamp(us, knots.front().time_us, knots.back().time_us);
    double x = static_cast<double>(us);
    size_t hi = left_index(xs, x), lo = hi - 1;
    TimedPose p;
    p.time_us = us;
    p.x = lerp_sp(xs[lo], xs[hi], knots[lo].x, knots[hi].x, x);
    p.y = lerp_sp(xs[lo], xs[hi], knots[lo].y, knots[hi].y, x);
    p.heading = principal_value(lerp_sp(xs[lo], xs[hi], hs[lo], hs[hi], x));
    p.vx = lerp_sp(xs[lo], xs[hi], knots[lo].vx, knots[hi].vx, x);
    p.vy = lerp_sp(xs[lo], xs[hi], knots[lo].vy, knots[hi].vy, x);
    p.ax = lerp_sp(xs[lo], xs[hi], knots[lo].ax, knots[hi].ax, x);
    p.ay = lerp_sp(xs[lo], xs[hi], knots[lo].ay, knots[hi].ay, x);
    out[i] = p;
  }
  return out;
}

}  // namespace

TimedPose knot_from_ego(const scene::EgoState& ego) {
  SimState s = initial_sim_state(ego);
  TimedPose k;
  k.time_us = ego.time_us;
  k.x = s.x;
  k.y = s.y;
  k.heading = s.heading;
  k.vx = s.vx;
  k.vy = s.vy;
  k.ax = s.ax;
  k.ay = s.ay;
  return k;
}

std::vector<TimedPose> reference_from_local(const scene::EgoState& ego, const std::vector<geom::Pose2>& poses,
                                            double interval_s, double horizon_s) {
  if (poses.empty()) throw Error("trajectory has no poses");
  for (size_t i = 0; i < poses.size(); ++i)
    if (!std::isfinite(poses[i].x) || !std::isfinite(poses[i].y) || !std::isfinite(poses[i].heading))
      throw Error("trajectory pose " + std::to_string(i) + " is not finite");
  // n = len(arange(0, horizon, interval))
  int n = static_cast<int>(std::ceil((horizon_s - 0.0) / interval_s));
  n = std::min<int>(n, poses.size());
  const double T0 = static_cast<double>(ego.time_us) / 1e6;
  const double c = std::cos(ego.rear_axle.heading), s = std::sin(ego.rear_axle.heading);
  std::vector<TimedPose> knots;
  knots.push_back(knot_from_ego(ego));
  for (int k = 0; k < n; ++k) {
    const auto& p = poses[k];
    double tau = ((static_cast<double>(k) * interval_s) + interval_s) + T0;
    TimedPose q;
    q.time_us = static_cast<int64_t>(tau * 1e6);
    q.x = (c * p.x + (-s) * p.y) + ego.rear_axle.x;
    q.y = (s * p.x + c * p.y) + ego.rear_axle.y;
    double cp = std::cos(p.heading), sp = std::sin(p.heading);
    q.heading = std::atan2(s * cp + c * sp, c * cp + (-s) * sp);
    knots.push_back(q);
  }
  return sample_knots(knots, ego.time_us);
}

std::vector<TimedPose> reference_from_global(const scene::EgoState& ego, const std::vector<TimedPose>& knots) {
  return sample_knots(knots, ego.time_us);
}

States simulate(const SimState& init, const std::vector<geom::Pose2>& reference) {
  std::vector<TimedPose> r(reference.size());
  for (size_t i = 0; i < r.size(); ++i) {
    r[i].x = reference[i].x;
    r[i].y = reference[i].y;
    r[i].heading = reference[i].heading;
  }
  return simulate(init, r);
}

namespace {
constexpr int kLqrHorizon = 10;

// The lateral LQR's steering-rate command (nuPlan's LQRTracker._lateral_lqr_controller): the
// error dynamics (lateral error, heading error, steering) propagated over the horizon with the
// planned speeds and curvatures, then the one-step gain for a constant steering rate.
double lateral_command(double e_lat, double e_head, double steering, double v, double a_cmd, const double (&kappa)[kLqrHorizon]) {
  const double dt = kDt;
  const double Qlat[3] = {1.0, 10.0, 0.0};
  const double R_lat = 1.0;
  double A[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  double Bv[3] = {0, 0, 0};
  double g[3] = {0, 0, 0};
  double vj = v;
  double run = 0.0;
  for (int j = 0; j < kLqrHorizon; ++j) {
    if (j > 0) {
      run += a_cmd * dt;
      vj = v + run;
    }
    double m01 = vj * dt, m12 = vj * dt / kWheelBase;
    // M = I + [[0,m01,0],[0,0,m12],[0,0,0]]
    double nA[3][3];
    for (int c = 0; c < 3; ++c) {
      nA[0][c] = A[0][c] + m01 * A[1][c];
      nA[1][c] = A[1][c] + m12 * A[2][c];
      nA[2][c] = A[2][c];
    }
    std::copy(&nA[0][0], &nA[0][0] + 9, &A[0][0]);
    double nB[3] = {Bv[0] + m01 * Bv[1], Bv[1] + m12 * Bv[2], Bv[2] + dt};
    std::copy(nB, nB + 3, Bv);
    double gj1 = -vj * kappa[j] * dt;
    double ng[3] = {g[0] + m01 * g[1], (g[1] + m12 * g[2]) + gj1, g[2]};
    std::copy(ng, ng + 3, g);
  }
  double x0[3] = {e_lat, e_head, steering};
  double e0[3];
  for (int a = 0; a < 3; ++a) e0[a] = A[a][0] * x0[0] + A[a][1] * x0[1] + A[a][2] * x0[2] + g[a];
  e0[1] = geom::wrap_angle(e0[1]);
  e0[2] = geom::wrap_angle(e0[2]);
  double num = Bv[0] * Qlat[0] * e0[0] + Bv[1] * Qlat[1] * e0[1] + Bv[2] * Qlat[2] * e0[2];
  double den = Bv[0] * Qlat[0] * Bv[0] + Bv[1] * Qlat[1] * Bv[1] + Bv[2] * Qlat[2] * Bv[2] + R_lat;
  return -num / den;
}

// One step of the kinematic bicycle (batch_kinematic_bicycle.py) under acceleration and
// steering-rate commands, with their first-order lags.
SimState bicycle_step(const SimState& s, double a_cmd, double u) {
  const double dt = kDt, v = s.vx;
  SimState n;
  double a_new = dt / (dt + 0.2) * (a_cmd - s.ax) + s.ax;
  double d_ideal = dt * u + s.steering;
  double d_new = dt / (dt + 0.05) * (d_ideal - s.steering) + s.steering;
  double rate = (d_new - s.steering) / dt;
  n.x = s.x + (v * std::cos(s.heading)) * dt;
  n.y = s.y + (v * std::sin(s.heading)) * dt;
  n.heading = principal_value(s.heading + ((v * std::tan(s.steering)) / kWheelBase) * dt);
  n.vx = v + a_new * dt;
  n.vy = 0.0;
  n.steering = std::clamp(s.steering + rate * dt, -kPi / 3.0, kPi / 3.0);
  n.steering_rate = rate;
  n.yaw_rate = n.vx * std::tan(n.steering) / kWheelBase;
  n.yaw_accel = (n.yaw_rate - s.yaw_rate) / dt;
  n.ax = a_new;
  n.ay = 0.0;
  return n;
}
}  // namespace

States simulate(const SimState& init, const std::vector<TimedPose>& ref) {
  if (ref.size() != static_cast<size_t>(kNumStates)) throw Error("simulate: need 41 reference states");
  std::vector<double> vel, curv;
  fit_profiles(ref, vel, curv);
  const double dt = kDt;
  const int N = kLqrHorizon;
  const double q_lon = 10.0, r_lon = 1.0;
  States out(kNumStates);
  out[0] = init;
  for (int k = 0; k < kSimSteps; ++k) {
    const SimState& s = out[k];
    const TimedPose& r = ref[k];
    double e_lat = -(s.x - r.x) * std::sin(r.heading) + (s.y - r.y) * std::cos(r.heading);
    double e_head = geom::wrap_angle(s.heading - r.heading);
    double v = s.vx;
    int jstar = std::min(k + N, kSimSteps - 1);
    double v_ref = vel[jstar];
    double kappa[kLqrHorizon];
    for (int j = 0; j < N; ++j) kappa[j] = (k + j < jstar) ? curv[k + j] : curv[jstar];
    double a_cmd, u;
    if (v_ref <= 0.2 && v <= 0.2) {
      a_cmd = -0.5 * (v - v_ref);
      u = 0.0;
    } else {
      const double B = N * dt;
      a_cmd = -1.0 / (B * q_lon * B + r_lon) * B * q_lon * (v - v_ref);
      u = lateral_command(e_lat, e_head, s.steering, v, a_cmd, kappa);
    }
    out[k + 1] = bicycle_step(s, a_cmd, u);
  }
  return out;
}

}  // namespace prix::eval
