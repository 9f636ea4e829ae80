#include <algorithm>
#include <array>
#include <cmath>
#include <map>

#include "prix/core/error.h"
#include "prix/eval/scorer.h"
#include "prix/eval/scorer_params.h"

namespace prix::eval {

double np_sum(const double* a, size_t n) {
  if (n < 8) {
    double r = 0.0;  // numpy starts from -0.0/0.0; identical for finite inputs
    for (size_t i = 0; i < n; ++i) r += a[i];
    return r;
  }
  if (n <= 128) {
    double r[8];
    for (int j = 0; j < 8; ++j) r[j] = a[j];
    size_t i = 8;
    for (; i < n - (n % 8); i += 8)
      for (int j = 0; j < 8; ++j) r[j] += a[i + j];
    double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; ++i) res += a[i];
    return res;
  }
  size_t n2 = n / 2;
  n2 -= n2 % 8;
  return np_sum(a, n2) + np_sum(a + n2, n - n2);
}

double np_round8(double x) { return std::nearbyint(x * 1e8) / 1e8; }

namespace {
// Weights w (size W) with sum_j w_j y_j = d-th derivative at `at` of the degree-p least-squares
// polynomial through (u_j, y_j).
std::vector<double> fit_weights(const std::vector<double>& u, int p, int d, double at) {
  const int W = static_cast<int>(u.size()), m = p + 1;
  std::vector<double> G(m * m, 0.0);
  std::vector<double> pw(m);
  for (int j = 0; j < W; ++j) {
    pw[0] = 1.0;
    for (int k = 1; k < m; ++k) pw[k] = pw[k - 1] * u[j];
    for (int a = 0; a < m; ++a)
      for (int b = 0; b < m; ++b) G[a * m + b] += pw[a] * pw[b];
  }
  std::vector<double> e(m, 0.0);
  for (int k = d; k < m; ++k) {
    double f = 1.0;
    for (int q = 0; q < d; ++q) f *= (k - q);
    e[k] = f * std::pow(at, k - d);
  }
  // Solve G z = e (Gaussian elimination with partial pivoting; m <= 4).
  std::vector<double> A = G;
  std::vector<double> z = e;
  for (int c = 0; c < m; ++c) {
    int piv = c;
    for (int r = c + 1; r < m; ++r)
      if (std::fabs(A[r * m + c]) > std::fabs(A[piv * m + c])) piv = r;
    if (piv != c) {
      for (int k = 0; k < m; ++k) std::swap(A[c * m + k], A[piv * m + k]);
      std::swap(z[c], z[piv]);
    }
    for (int r = c + 1; r < m; ++r) {
      double f = A[r * m + c] / A[c * m + c];
      for (int k = c; k < m; ++k) A[r * m + k] -= f * A[c * m + k];
      z[r] -= f * z[c];
    }
  }
  for (int r = m - 1; r >= 0; --r) {
    double t = z[r];
    for (int k = r + 1; k < m; ++k) t -= A[r * m + k] * z[k];
    z[r] = t / A[r * m + r];
  }
  std::vector<double> w(W, 0.0);
  for (int j = 0; j < W; ++j) {
    double pwj = 1.0, s = 0.0;
    for (int k = 0; k < m; ++k) {
      s += pwj * z[k];
      pwj *= u[j];
    }
    w[j] = s;
  }
  return w;
}
}  // namespace

namespace {
// Filter weights depend only on (n, W, p, d): interior row, then the h leading and h trailing
// edge rows. Cached per thread (the scorer calls the same handful of filters every time).
struct SgWeights {
  std::vector<double> interior;
  std::vector<std::vector<double>> head, tail;
};
const SgWeights& sg_weights(int n, int W, int p, int d) {
  thread_local std::map<std::array<int, 4>, SgWeights> cache;
  std::array<int, 4> key{n, W, p, d};
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  SgWeights w;
  const int h = W / 2;
  std::vector<double> u(W);
  double c = (W % 2 == 1) ? h : h - 0.5;
  for (int j = 0; j < W; ++j) u[j] = j - c;
  w.interior = fit_weights(u, p, d, 0.0);
  double ce = (W - 1) / 2.0;
  for (int j = 0; j < W; ++j) u[j] = j - ce;
  for (int i = 0; i < h; ++i) w.head.push_back(fit_weights(u, p, d, i - ce));
  for (int i = n - h; i < n; ++i) w.tail.push_back(fit_weights(u, p, d, (i - (n - W)) - ce));
  return cache.emplace(key, std::move(w)).first->second;
}
}  // namespace

std::vector<double> savgol(const std::vector<double>& y, int window, int p, int d, double delta) {
  const int n = static_cast<int>(y.size());
  const int W = std::min(window, n);
  if (p >= W) throw Error("savgol: polyorder must be less than window");
  const int h = W / 2;
  const double scale = std::pow(delta, d);
  const SgWeights& w = sg_weights(n, W, p, d);
  std::vector<double> out(n, 0.0);
  const int start_off = (W % 2 == 1) ? -h : -h + 1;
  for (int i = h; i <= n - h - 1; ++i) {
    double s = 0.0;
    for (int j = 0; j < W; ++j) s += w.interior[j] * y[i + start_off + j];
    out[i] = s / scale;
  }
  for (int i = 0; i < h; ++i) {
    double s = 0.0;
    for (int j = 0; j < W; ++j) s += w.head[i][j] * y[j];
    out[i] = s / scale;
  }
  for (int i = n - h; i < n; ++i) {
    double s = 0.0;
    for (int j = 0; j < W; ++j) s += w.tail[i - (n - h)][j] * y[n - W + j];
    out[i] = s / scale;
  }
  return out;
}

namespace {
double mean_spacing(const std::vector<double>& t) {
  std::vector<double> d(t.size() - 1);
  for (size_t i = 0; i + 1 < t.size(); ++i) {
    d[i] = t[i + 1] - t[i];
    if (!(d[i] > 0)) throw Error("comfort: time axis not increasing");
  }
  return np_sum(d.data(), d.size()) / static_cast<double>(d.size());
}
std::vector<double> round8(std::vector<double> v) {
  for (auto& x : v) x = np_round8(x);
  return v;
}
bool within(const std::vector<double>& v, double lo, double hi) {
  for (double x : v)
    if (!(x > lo && x < hi)) return false;
  return true;
}
std::vector<double> phase_unwrap(const States& s) {
  const double two_pi = 2.0 * M_PI;
  std::vector<double> out(s.size());
  double adj = 0.0;
  out[0] = s[0].heading;
  for (size_t i = 1; i < s.size(); ++i) {
    adj += std::nearbyint((s[i].heading - s[i - 1].heading) / two_pi);
    out[i] = s[i].heading - two_pi * adj;
  }
  return out;
}
template <class F>
std::vector<double> field(const States& s, F f) {
  std::vector<double> v(s.size());
  for (size_t i = 0; i < s.size(); ++i) v[i] = f(s[i]);
  return v;
}
}  // namespace

std::array<bool, 6> comfort_v1(const States& s, const std::vector<double>& t) {
  const int n = static_cast<int>(s.size());
  const double dx = mean_spacing(t);
  auto ax = field(s, [](const SimState& q) { return q.ax; });
  auto ay = field(s, [](const SimState& q) { return q.ay; });
  auto amag = field(s, [](const SimState& q) { return std::hypot(q.ax, q.ay); });
  auto yaw = phase_unwrap(s);
  std::array<bool, 6> r{};
  const ComfortBounds& B = navsim_scorer_params().comfort;
  r[0] = within(round8(savgol(ax, n, 2)), B.min_lon_accel, B.max_lon_accel);
  r[1] = within(round8(savgol(ay, n, 2)), -B.max_abs_lat_accel, B.max_abs_lat_accel);
  r[2] = within(round8(savgol(round8(savgol(amag, 8, 2)), n, 2, 1, dx)), -B.max_abs_jerk, B.max_abs_jerk);
  r[3] = within(round8(savgol(round8(savgol(ax, 8, 2)), n, 2, 1, dx)), -B.max_abs_lon_jerk, B.max_abs_lon_jerk);
  r[4] = within(round8(savgol(yaw, 5, 3, 2, dx)), -B.max_abs_yaw_accel, B.max_abs_yaw_accel);
  r[5] = within(round8(savgol(yaw, 5, 2, 1, dx)), -B.max_abs_yaw_rate, B.max_abs_yaw_rate);
  return r;
}

std::array<bool, 6> comfort_v2(const States& s, const std::vector<double>& t) {
  const double dx = mean_spacing(t);
  const double d = scene::EgoVehicle::kRearAxleToCenter;
  auto acx = field(s, [&](const SimState& q) { return (q.ax + d * q.yaw_rate * q.yaw_rate) + d * q.yaw_accel; });
  auto acy = field(s, [&](const SimState& q) { return (q.ay + 0.0 * q.yaw_rate * q.yaw_rate) + 0.0 * q.yaw_accel; });
  auto amag = field(s, [](const SimState& q) { return std::hypot(q.ax, q.ay); });
  auto yaw = phase_unwrap(s);
  std::array<bool, 6> r{};
  auto acx_s = round8(savgol(acx, 8, 2));
  const ComfortBounds& B = navsim_scorer_params().comfort;
  r[0] = within(acx_s, B.min_lon_accel, B.max_lon_accel);
  r[1] = within(round8(savgol(acy, 8, 2)), -B.max_abs_lat_accel, B.max_abs_lat_accel);
  r[2] = within(round8(savgol(round8(savgol(amag, 8, 2)), 15, 2, 1, dx)), -B.max_abs_jerk, B.max_abs_jerk);
  r[3] = within(round8(savgol(acx_s, 15, 2, 1, dx)), -B.max_abs_lon_jerk, B.max_abs_lon_jerk);
  r[4] = within(round8(savgol(yaw, 5, 3, 2, dx)), -B.max_abs_yaw_accel, B.max_abs_yaw_accel);
  r[5] = within(round8(savgol(yaw, 5, 2, 1, dx)), -B.max_abs_yaw_rate, B.max_abs_yaw_rate);
  return r;
}

EcResult extended_comfort(const States& cur, const States& prev, double delta_t_s) {
  if (!(delta_t_s > 0 && delta_t_s < 0.55)) throw Error("EC: consecutive scenes must be 0 < dt < 0.55 s apart");
  int o = static_cast<int>(std::nearbyint(delta_t_s / 0.1));
  int n = kNumStates - o;
  States c(cur.begin(), cur.begin() + n), p(prev.begin() + o, prev.begin() + o + n);
  std::vector<double> t(n);
  for (int i = 0; i < n; ++i) t[i] = i * 0.1;
  double dx = mean_spacing(t);
  auto feats = [&](const States& s, int which) {
    auto amag = field(s, [](const SimState& q) { return std::hypot(q.ax, q.ay); });
    auto acc = round8(savgol(amag, 8, 2));
    if (which == 0) return acc;
    if (which == 1) return round8(savgol(acc, 15, 2, 1, dx));
    auto yaw = phase_unwrap(s);
    if (which == 2) return round8(savgol(yaw, 5, 2, 1, dx));
    return round8(savgol(yaw, 5, 2, 2, dx));
  };
  double rms[4];
  for (int k = 0; k < 4; ++k) {
    auto a = feats(c, k), b = feats(p, k);
    std::vector<double> sq(n);
    for (int i = 0; i < n; ++i) sq[i] = (a[i] - b[i]) * (a[i] - b[i]);
    rms[k] = std::sqrt(np_sum(sq.data(), n) / n);
  }
  EcResult r;
  r.rms_acc = rms[0];
  r.rms_jerk = rms[1];
  r.rms_yaw_rate = rms[2];
  r.rms_yaw_accel = rms[3];
  const ExtendedComfortBounds& B = navsim_scorer_params().extended_comfort;
  r.ec = (rms[0] <= B.max_rms_accel && rms[1] <= B.max_rms_jerk && rms[2] <= B.max_rms_yaw_rate && rms[3] <= B.max_rms_yaw_accel)
             ? 1.0
             : 0.0;
  return r;
}

}  // namespace prix::eval
