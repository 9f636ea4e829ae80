#include "prix/train/kmeans.h"

#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "prix/core/error.h"

namespace prix::train {
namespace {

// Uniform in [0, 1) from the top 53 bits: portable, unlike std::uniform_real_distribution.
double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

double sqdist(const double* a, const double* b, size_t d) {
  double s = 0.0;
  for (size_t i = 0; i < d; ++i) {
    const double t = a[i] - b[i];
    s += t * t;
  }
  return s;
}

// k-means++: first centre uniform, then each next one with probability ∝ D(x)^2.
std::vector<double> init_pp(const std::vector<double>& x, size_t n, size_t d, int k, std::mt19937_64& rng) {
  std::vector<double> c(static_cast<size_t>(k) * d);
  size_t first = static_cast<size_t>(uniform01(rng) * n);
  if (first >= n) first = n - 1;
  std::copy(&x[first * d], &x[first * d] + d, c.begin());
  std::vector<double> d2(n);
  for (size_t i = 0; i < n; ++i) d2[i] = sqdist(&x[i * d], &c[0], d);
  for (int m = 1; m < k; ++m) {
    double total = 0.0;
    for (double v : d2) total += v;
    size_t pick = 0;
    if (total <= 0.0) {  // all points coincide with chosen centres: take any
      pick = static_cast<size_t>(uniform01(rng) * n);
      if (pick >= n) pick = n - 1;
    } else {
      const double r = uniform01(rng) * total;
      double acc = 0.0;
      pick = n - 1;
      for (size_t i = 0; i < n; ++i) {
        acc += d2[i];
        if (acc > r) {
          pick = i;
          break;
        }
      }
    }
    std::copy(&x[pick * d], &x[pick * d] + d, &c[m * d]);
    for (size_t i = 0; i < n; ++i) d2[i] = std::min(d2[i], sqdist(&x[i * d], &c[m * d], d));
  }
  return c;
}

KMeansResult lloyd(const std::vector<double>& x, size_t n, size_t d, int k, std::vector<double> c,
                   const KMeansOptions& opt) {
  KMeansResult r;
  std::vector<int> lab(n, -1);
  std::vector<double> best_d2(n);
  std::vector<double> sum(static_cast<size_t>(k) * d);
  std::vector<size_t> cnt(k);
  int it = 0;
  for (; it < opt.max_iter; ++it) {
    for (size_t i = 0; i < n; ++i) {
      double bd = std::numeric_limits<double>::infinity();
      int bj = 0;
      for (int j = 0; j < k; ++j) {
        const double dd = sqdist(&x[i * d], &c[j * d], d);
        if (dd < bd) {
          bd = dd;
          bj = j;
        }
      }
      lab[i] = bj;
      best_d2[i] = bd;
    }
    std::fill(sum.begin(), sum.end(), 0.0);
    std::fill(cnt.begin(), cnt.end(), 0);
    for (size_t i = 0; i < n; ++i) {
      ++cnt[lab[i]];
      for (size_t t = 0; t < d; ++t) sum[lab[i] * d + t] += x[i * d + t];
    }
    double shift = 0.0;
    for (int j = 0; j < k; ++j) {
      std::vector<double> nc(d);
      if (cnt[j] == 0) {  // empty cluster: move it to the worst-served point
        size_t far = 0;
        for (size_t i = 1; i < n; ++i)
          if (best_d2[i] > best_d2[far]) far = i;
        std::copy(&x[far * d], &x[far * d] + d, nc.begin());
        best_d2[far] = 0.0;
      } else {
        for (size_t t = 0; t < d; ++t) nc[t] = sum[j * d + t] / static_cast<double>(cnt[j]);
      }
      shift = std::max(shift, sqdist(nc.data(), &c[j * d], d));
      std::copy(nc.begin(), nc.end(), &c[j * d]);
    }
    if (shift <= opt.tol) {
      ++it;
      break;
    }
  }
  // Final assignment and inertia against the final centroids.
  double inertia = 0.0;
  for (size_t i = 0; i < n; ++i) {
    double bd = std::numeric_limits<double>::infinity();
    int bj = 0;
    for (int j = 0; j < k; ++j) {
      const double dd = sqdist(&x[i * d], &c[j * d], d);
      if (dd < bd) {
        bd = dd;
        bj = j;
      }
    }
    lab[i] = bj;
    inertia += bd;
  }
  r.centroids = std::move(c);
  r.labels = std::move(lab);
  r.inertia = inertia;
  r.iterations = it;
  return r;
}

}  // namespace

KMeansResult kmeans(const std::vector<double>& data, size_t n, size_t dim, const KMeansOptions& opt) {
  if (opt.k < 1) throw Error("kmeans: k must be >= 1 (got " + std::to_string(opt.k) + ")");
  if (n < static_cast<size_t>(opt.k))
    throw Error("kmeans: need at least k = " + std::to_string(opt.k) + " points, got " + std::to_string(n));
  if (dim == 0 || data.size() != n * dim)
    throw Error("kmeans: data has " + std::to_string(data.size()) + " values, expected " + std::to_string(n) +
                " x " + std::to_string(dim));
  if (opt.restarts < 1) throw Error("kmeans: restarts must be >= 1");
  if (opt.max_iter < 1) throw Error("kmeans: max_iter must be >= 1");
  for (size_t i = 0; i < data.size(); ++i)
    if (!std::isfinite(data[i])) throw Error("kmeans: point " + std::to_string(i / dim) + " is not finite");
  std::mt19937_64 rng(opt.seed);
  KMeansResult best;
  best.inertia = std::numeric_limits<double>::infinity();
  for (int r = 0; r < opt.restarts; ++r) {
    KMeansResult cur = lloyd(data, n, dim, opt.k, init_pp(data, n, dim, opt.k, rng), opt);
    if (cur.inertia < best.inertia) best = std::move(cur);
  }
  return best;
}

}  // namespace prix::train
