#include "prix/infer/flops.h"

#include "prix/core/error.h"

namespace prix::infer {

namespace {
double conv(double cin, double cout, double k, double hout, double wout) { return 2 * cin * cout * k * k * hout * wout; }
double linear(double rows, double in, double out) { return 2 * rows * in * out; }
// Multi-head attention with packed projections: Lq queries against Lk keys, width E.
double mha(double lq, double lk, double e) {
  return linear(lq, e, e) + 2 * linear(lk, e, e) + 2 * (2 * lq * lk * e) + linear(lq, e, e);
}
}  // namespace

double FlopCount::total() const {
  double t = 0;
  for (auto& kv : by_part) t += kv.second;
  return t;
}

double resnet_encoder_flops(const std::string& arch, int w, int H, int W) {
  std::vector<int> counts;
  bool bneck = arch == "resnet50";
  if (arch == "resnet18") counts = {2, 2, 2, 2};
  else if (arch == "resnet34" || arch == "resnet50") counts = {3, 4, 6, 3};
  else throw Error("unknown backbone '" + arch + "'");
  auto out = [](double s, int stride) { return std::floor((s - 1) / stride) + 1; };  // k3 p1 / k1 p0 / k7 p3
  double h = out(H, 2), ww = out(W, 2);
  double f = conv(3, w, 7, h, ww);
  h = out(h, 2), ww = out(ww, 2);  // maxpool
  double in = w;
  for (int s = 0; s < 4; ++s) {
    const double width = w << s;
    for (int b = 0; b < counts[s]; ++b) {
      const int stride = (b == 0 && s > 0) ? 2 : 1;
      const double ho = out(h, stride), wo = out(ww, stride);
      const double outc = bneck ? 4 * width : width;
      if (bneck) {
        f += conv(in, width, 1, h, ww) + conv(width, width, 3, ho, wo) + conv(width, outc, 1, ho, wo);
      } else {
        f += conv(in, width, 3, ho, wo) + conv(width, width, 3, ho, wo);
      }
      if (stride != 1 || in != outc) f += conv(in, outc, 1, ho, wo);
      in = outc, h = ho, ww = wo;
    }
  }
  return f;
}

FlopCount count_flops(const model::ModelConfig& c, int B, bool value_proj_per_frame, bool aux) {
  FlopCount fc;
  if (c.architecture == "ego_status_mlp") {
    const double h = c.ego_mlp_hidden;
    fc.by_part["mlp"] = B * (linear(1, c.status_dim, h) + 2 * linear(1, h, h) + linear(1, h, 3.0 * c.num_poses));
    return fc;
  }
  const double E = c.d_model, K = c.num_anchors, T = c.num_poses, A = c.num_agents;
  const double gh = c.grid_h, gw = c.grid_w, G = gh * gw;
  const double h5 = c.tokens_h(), w5 = c.tokens_w(), T5 = h5 * w5;
  fc.by_part["encoder"] = resnet_encoder_flops(c.backbone, c.backbone_base_width, c.image_h, c.image_w);
  double cart = 0;
  const double tok = (double)c.cart_pool_h * c.cart_pool_w;
  auto cart_flops = [&](double D) {
    double per_block = 4 * linear(tok, D, D) + 2 * (2 * tok * tok * D) + 2 * linear(tok, D, c.cart_mlp_ratio * D);
    return c.cart_blocks * per_block;
  };
  for (int ci : c.stage_channels()) {
    if (c.cart_mode == "shared") cart += conv(ci, c.cart_dim, 1, c.cart_pool_h, c.cart_pool_w) * 2 + cart_flops(c.cart_dim);
    else if (c.cart_mode == "separate") cart += cart_flops(ci);
  }
  fc.by_part["cart"] = cart;
  fc.by_part["fpn"] = conv(c.c5_channels(), c.fpn_dim, 1, h5, w5) + conv(c.fpn_dim, c.fpn_dim, 3, 2 * h5, 2 * w5) +
                      conv(c.fpn_dim, c.fpn_dim, 3, gh, gw);
  fc.by_part["memory"] = conv(c.c5_channels(), E, 1, h5, w5) + linear(1, c.status_dim, E) + linear(G, E + c.fpn_dim, E);
  const double Lq = 1 + A, Lk = T5 + 1;
  fc.by_part["decoder"] = c.tf_layers * (mha(Lq, Lq, E) + mha(Lq, Lk, E) + 2 * linear(Lq, E, c.tf_ffn));
  double head = 0;
  if (c.planner == "diffusion") {
    const double value_proj = conv(E, E, 3, gh, gw);
    double per_step = linear(K, T * 64, E) + linear(K, E, E) + linear(1, E, 4 * E) + linear(1, 4 * E, E);
    double per_layer = linear(K, E, T) + linear(K, E, E) + mha(K, A, E) + mha(K, 1, E) + 2 * linear(K, E, c.diff_ffn) +
                       linear(1, E, 2 * E) + 2 * linear(K, E, E) + linear(K, E, 1) + 2 * linear(K, E, E) +
                       linear(K, E, 3 * T);
    per_step += c.diff_layers * per_layer;
    head = 2 * per_step + c.diff_layers * value_proj * (value_proj_per_frame ? 1 : 2);
  } else if (c.planner == "mlp") {
    head = linear(1, 2 * E, 1024) + linear(1, 1024, 3 * T);
  } else if (c.planner == "transformer") {
    const double P = 16 * 16 + 1 + A;
    head = 2 * (mha(T, T, E) + mha(T, P, E) + 2 * linear(T, E, c.tf_ffn)) + linear(T, E, 3);
  } else {
    head = linear(1, 2 * E, E) + 2 * (T * 2 * (4 * E * E + 4 * E * E)) + linear(T, E, 3);
  }
  fc.by_part["head"] = head;
  if (aux)
    fc.by_part["aux"] = linear(A, E, c.agent_mlp_hidden) + linear(A, c.agent_mlp_hidden, 5) + linear(A, E, 1) +
                        conv(c.fpn_dim, c.fpn_dim, 3, gh, gw) + conv(c.fpn_dim, c.bev_classes, 1, gh, gw);
  for (auto& kv : fc.by_part) kv.second *= B;
  return fc;
}

}  // namespace prix::infer
