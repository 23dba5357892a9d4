#include <gtest/gtest.h>

#include <bit>

#include <random>
#include <unsupported/Eigen/MatrixFunctions>

#include "drape/dynamics/dense_kernel.hpp"
#include "drape/dynamics/rollout.hpp"
#include "drape/error.hpp"
#include "isa_paths.hpp"

using namespace drape;

namespace {

std::mt19937 rng(7);

MatrixRM random_matrix(int rows, int cols, float scale) {
  std::normal_distribution<float> n(0, scale);
  MatrixRM m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = n(rng);
  return m;
}

// A small model; with `constant` the last layers ignore their input, so g, kappa, c, m are the
// constants given (kappa, c, m through softplus, as the model applies it).
DynamicsModel small_model(int d_z, bool constant, Eigen::Vector4f outputs = {0.3f, -2.0f, -1.0f, 0.5f}) {
  DynamicsModel m;
  m.latent_dim = d_z;
  m.feature_mean = Eigen::VectorXf::Zero(96);
  m.feature_std = Eigen::VectorXf::Ones(96);
  m.z_ref = Eigen::VectorXf::LinSpaced(d_z, -1, 1);
  for (int n = 0; n < 4; ++n) {
    ForceNet& net = m.nets[n];
    net.positive = n != kPoseForce;
    const std::vector<int> dims{m.input_dim(), 24, 24, 24, d_z};
    for (std::size_t l = 0; l + 1 < dims.size(); ++l) {
      Dense d;
      d.weight = random_matrix(dims[l + 1], dims[l], 0.3f / std::sqrt(float(dims[l])));
      d.bias = random_matrix(dims[l + 1], 1, 0.1f);
      net.layers.push_back(d);
    }
    Dense& last = net.layers.back();
    if (constant) last.weight.setZero();
    last.bias.setConstant(outputs[n]);
    if (!constant) last.weight *= 0.1f;
  }
  return m;
}

float softplus(float x) { return std::log1p(std::exp(x)); }

MatrixRM random_features(int frames) { return random_matrix(frames, 96, 1.0f); }

}  // namespace

TEST(Rollout, MatchesTheClosedFormLinearRecurrence) {
  const Eigen::Vector4f out{0.3f, -2.0f, -1.0f, 0.5f};
  DynamicsModel m = small_model(6, true, out);
  const double g = out[0], kappa = softplus(out[1]), c = softplus(out[2]), mass = softplus(out[3]);
  const int T = 200;
  MatrixRM z0 = random_matrix(1, 6, 1.0f);
  for (const Integrator integrator : {Integrator::kSemiImplicitEuler, Integrator::kImplicitSpringDamper}) {
    m.integrator = integrator;
    for (const Gains gains : {Gains{}, Gains{2.0, 0.5, 1.5}, Gains{0.0, 1.0, 3.0}}) {
      const RolloutResult r = rollout(m, random_features(T), 1, T, z0, gains);
      // Per dimension, x_t = (z_t - z*, v_t) obeys x_t = A x_{t-1}: x_t = A^t x_0.
      const double s = gains.spring * kappa / mass, d = gains.damping * c / mass;
      Eigen::Matrix2d A;
      if (integrator == Integrator::kSemiImplicitEuler) {
        A << 1 - s, 1 - d, -s, 1 - d;
      } else {  // v_t = (v_{t-1} - s x_{t-1}) / (1 + d + s), x_t = x_{t-1} + v_t
        const double q = 1 / (1 + d + s);
        A << 1 - s * q, q, -s * q, q;
      }
      for (int dim = 0; dim < 6; ++dim) {
        const double z_star = m.z_ref[dim] + gains.pose * g / (gains.spring * kappa);
        const Eigen::Vector2d x0(z0(0, dim) - z_star, 0.0);
        for (int t : {1, 2, 10, 57, 199}) {
          const Eigen::Matrix2d At = A.pow(double(t));
          const Eigen::Vector2d x = At * x0;
          EXPECT_NEAR(r.z(t, dim), x[0] + z_star, 2e-4 * (1 + std::abs(z_star))) << dim << " " << t;
          EXPECT_NEAR(r.v(t, dim), x[1], 2e-4) << dim << " " << t;
        }
      }
    }
  }
}

TEST(Rollout, TheImplicitSpringDamperSettlesWhereThePapersUpdateBlowsUp) {
  // kappa / m = softplus(3) / softplus(-2.8), about 52: far past the explicit update's stable
  // range (about 4 - 2 c / m).
  DynamicsModel m = small_model(4, true, {0.5f, 3.0f, -1.0f, -2.8f});
  const MatrixRM z0 = random_matrix(1, 4, 1.0f);
  EXPECT_THROW(rollout(m, random_features(400), 1, 400, z0, Gains{}), NonFiniteError);
  m.integrator = Integrator::kImplicitSpringDamper;
  for (const Gains gains : {Gains{}, Gains{4.0, 0.0, 4.0}, Gains{4.0, 4.0, 4.0}}) {
    const RolloutResult r = rollout(m, random_features(400), 1, 400, z0, gains);
    const double z_star = m.z_ref[0] + gains.pose * 0.5 / (gains.spring * softplus(3.0f));
    EXPECT_NEAR(r.z(399, 0), z_star, 1e-4);
  }
}

TEST(Rollout, TheNetworksSeeTheStateClamped) {
  // Without the spring, the first step's velocity is a_pose g / m of the networks' inputs alone:
  // two initial states beyond the clamp give the same one, and different ones unclamped.
  DynamicsModel m = small_model(5, false);
  const MatrixRM f = random_features(2);
  const MatrixRM far = MatrixRM::Constant(1, 5, 40.0f), farther = MatrixRM::Constant(1, 5, 80.0f);
  const auto first_v = [&](const MatrixRM& z0) { return rollout(m, f, 1, 2, z0, Gains{1.0, 1.0, 0.0}).v.row(1).eval(); };
  EXPECT_GT((first_v(far) - first_v(farther)).norm(), 1e-4f);
  m.state_clip = 3.0f;
  EXPECT_EQ(first_v(far), first_v(farther));
  m.state_clip = 0.0f;
  EXPECT_THROW(DynamicsEngine{m}, Error);
}

TEST(Rollout, ThePoseForceIsLimitedBeyondItsTrainedRange) {
  // With no spring and a constant g, the first step's velocity is g / m: g itself within the
  // range, the soft limit beyond it (same as limit_pose_force), never past twice the range.
  const Eigen::Vector4f out{0.9f, -2.0f, -1.0f, 0.5f};
  DynamicsModel m = small_model(3, true, out);
  m.integrator = Integrator::kImplicitSpringDamper;
  const double mass = softplus(out[3]), c = softplus(out[2]);
  const auto first_v = [&](const DynamicsModel& model) {
    return rollout(model, random_features(2), 1, 2, MatrixRM::Zero(1, 3), Gains{1.0, 1.0, 0.0}).v.row(1).eval();
  };
  const double unlimited = first_v(m)(0);
  EXPECT_NEAR(unlimited, 0.9 / (mass + c), 1e-6);
  m.pose_force_range = Eigen::Vector3f(2.0f, 0.9f, 0.3f);
  const Eigen::RowVectorXf v = first_v(m);
  EXPECT_FLOAT_EQ(v(0), float(unlimited));  // inside: untouched
  EXPECT_FLOAT_EQ(v(1), float(unlimited));  // on the edge
  EXPECT_NEAR(v(2), (0.3 + 0.3 * std::tanh((0.9 - 0.3) / 0.3)) / (mass + c), 1e-6);
  EXPECT_LT(v(2) * (mass + c), 0.6);
  EXPECT_FLOAT_EQ(limit_pose_force(-5.0f, 0.5f), -limit_pose_force(5.0f, 0.5f));
  m.pose_force_range = Eigen::Vector3f(1.0f, 0.0f, 1.0f);
  EXPECT_THROW(DynamicsEngine{m}, Error);
  m.pose_force_range = Eigen::Vector2f(1.0f, 1.0f);
  EXPECT_THROW(DynamicsEngine{m}, Error);
}

TEST(Rollout, TheLatentStaysWithinItsRadiusOfZRef) {
  // No spring and no damping: a constant pose force runs the latent away, except that no step
  // takes it farther than the radius from z_ref; the velocity is the step taken.
  DynamicsModel m = small_model(4, true, {0.8f, -2.0f, -1.0f, 0.5f});
  m.integrator = Integrator::kImplicitSpringDamper;
  const Gains free{1.0, 0.0, 0.0};
  const MatrixRM z0 = MatrixRM(m.z_ref.transpose());
  const RolloutResult runaway = rollout(m, random_features(300), 1, 300, z0, free);
  EXPECT_GT((runaway.z.row(299) - z0).norm(), 1000.0f);
  m.latent_radius = 2.5f;
  const RolloutResult held = rollout(m, random_features(300), 1, 300, z0, free);
  for (int t = 0; t < 300; ++t) EXPECT_LE((held.z.row(t) - z0).norm(), 2.5f * (1 + 1e-5f)) << t;
  EXPECT_NEAR((held.z.row(299) - z0).norm(), 2.5f, 1e-4f);
  for (int t = 1; t < 300; ++t) EXPECT_LT((held.v.row(t) - (held.z.row(t) - held.z.row(t - 1))).norm(), 1e-5f) << t;
  // Inside the radius nothing changes.
  m.latent_radius = 1e6f;
  EXPECT_LT((rollout(m, random_features(300), 1, 300, z0, free).z - runaway.z).norm(), 1e-3f * runaway.z.norm());
  m.latent_radius = 0.0f;
  EXPECT_THROW(DynamicsEngine{m}, Error);
}

TEST(Rollout, FrameZeroHoldsTheInitialState) {
  const DynamicsModel m = small_model(5, false);
  const MatrixRM z0 = random_matrix(2, 5, 1.0f);
  const RolloutResult r = rollout(m, random_features(4), 1, 4, z0, Gains{});
  EXPECT_EQ(r.z.row(0), z0.row(0));
  EXPECT_EQ(r.z.row(4), z0.row(1));
  EXPECT_EQ(r.v.row(0).norm(), 0.0f);
}

TEST(Rollout, GainSemantics) {
  const Eigen::Vector4f out{0.4f, -1.5f, -0.5f, 0.2f};
  const DynamicsModel m = small_model(4, true, out);
  const int T = 600;
  const MatrixRM f = random_features(T);
  const MatrixRM at_rest = m.z_ref.transpose();
  // No pose force and starting at rest: nothing moves.
  EXPECT_EQ((rollout(m, f, 1, T, at_rest, {0.0, 1.0, 1.0}).z.rowwise() - m.z_ref.transpose()).cwiseAbs().maxCoeff(), 0.0f);
  // The spring settles at z_ref + a_pose g / (a_spring kappa): pose x2 doubles the offset, spring x2 halves it.
  const auto offset = [&](Gains gains) { return rollout(m, f, 1, T, at_rest, gains).z(T - 1, 0) - m.z_ref[0]; };
  const float base = offset({});
  EXPECT_NEAR(base, out[0] / softplus(out[1]), 1e-3);
  EXPECT_NEAR(offset({2.0, 1.0, 1.0}), 2 * base, 2e-3);
  EXPECT_NEAR(offset({1.0, 1.0, 2.0}), 0.5 * base, 1e-3);
  // Without the spring the latent drifts at the terminal velocity a_pose g / (a_damp c); damping x2 halves it.
  const auto drift = [&](Gains gains) { return rollout(m, f, 1, T, at_rest, gains).v(T - 1, 0); };
  EXPECT_NEAR(drift({1.0, 1.0, 0.0}), out[0] / softplus(out[2]), 1e-3);
  EXPECT_NEAR(drift({1.0, 2.0, 0.0}), 0.5f * out[0] / softplus(out[2]), 1e-3);
  EXPECT_THROW(rollout(m, f, 1, T, at_rest, {-1.0, 1.0, 1.0}), Error);
  EXPECT_THROW(rollout(m, f, 1, T, at_rest, {1.0, std::nan(""), 1.0}), Error);
}

TEST(Rollout, BatchesAndThreadsGiveTheSameNumbers) {
  test::for_each_isa([&](Isa) {
    const DynamicsModel m = small_model(20, false);
    const int T = 150, K = 6;
    const MatrixRM z0 = random_matrix(K, 20, 1.0f);
    const MatrixRM f = random_features(T);
    const RolloutResult batched = rollout(m, f, 1, T, z0, Gains{1.3, 0.7, 1.1}, 2);
    for (int threads : {1, 3, 4}) {
      const RolloutResult again = rollout(m, f, 1, T, z0, Gains{1.3, 0.7, 1.1}, threads);
      EXPECT_EQ(again.z, batched.z) << threads;
    }
    for (int k = 0; k < K; ++k) {
      const RolloutResult single = rollout(m, f, 1, T, z0.row(k), Gains{1.3, 0.7, 1.1}, 1);
      EXPECT_EQ(single.z, batched.z.middleRows(Eigen::Index(k) * T, T)) << k;
    }
    // K sequences, one per initial state.
    MatrixRM many(Eigen::Index(K) * T, 96);
    for (int k = 0; k < K; ++k) many.middleRows(Eigen::Index(k) * T, T) = random_features(T);
    const RolloutResult per_seq = rollout(m, many, K, T, z0, Gains{});
    for (int k = 0; k < K; ++k) {
      const RolloutResult single = rollout(m, many.middleRows(Eigen::Index(k) * T, T), 1, T, z0.row(k), Gains{});
      EXPECT_EQ(single.z, per_seq.z.middleRows(Eigen::Index(k) * T, T)) << k;
    }
  });
}

TEST(Rollout, ASequenceIgnoresTheOthersInItsBatch) {
  test::for_each_isa([&](Isa) {
    // 68 frames: the last chunk of the first layer's pose part has 3 frames, fewer than the 8 rows
    // at which the AMX kernel takes over, while the whole batch's would have 18.
    const DynamicsModel m = small_model(16, false);
    const int T = 68, K = 6;
    MatrixRM many(Eigen::Index(K) * T, 96);
    for (int k = 0; k < K; ++k) many.middleRows(Eigen::Index(k) * T, T) = random_features(T);
    const MatrixRM z0 = random_matrix(K, 16, 1.0f);
    const RolloutResult all = rollout(m, many, K, T, z0, Gains{});
    for (int k = 0; k < K; ++k)
      EXPECT_EQ(rollout(m, many.middleRows(Eigen::Index(k) * T, T), 1, T, z0.row(k), Gains{}).z,
                all.z.middleRows(Eigen::Index(k) * T, T)) << k;
  });
}

TEST(Rollout, ResumingFromAStateContinuesTheRollout) {
  test::for_each_isa([&](Isa) {
    const DynamicsModel m = small_model(12, false);
    const DynamicsEngine engine(m);
    const int T = 90;
    const MatrixRM f = random_features(T), z0 = random_matrix(1, 12, 1.0f);
    const RolloutResult full = engine.rollout(f, 1, T, z0, Gains{1.5, 0.5, 2.0});
    // The resumed rollout starts at frame `split` with the full rollout's state there; its
    // features are the full sequence's from that frame on (row 0 is never read). Its chunks of
    // frames end elsewhere: at split 20 its last has 5 frames where the full rollout's has 25.
    for (int split : {20, 37}) {
      const RolloutResult tail = engine.rollout(f.bottomRows(T - split), 1, T - split, full.z.row(split),
                                                Gains{1.5, 0.5, 2.0}, 2, full.v.row(split));
      EXPECT_EQ(tail.z, full.z.bottomRows(T - split)) << split;
      EXPECT_EQ(tail.v, full.v.bottomRows(T - split)) << split;
    }
    EXPECT_THROW(engine.rollout(f, 1, T, z0, Gains{}, 2, random_matrix(2, 12, 1.0f)), Error);
  });
}

TEST(Rollout, AnEngineGivesTheSameNumbersEveryTime) {
  const DynamicsModel m = small_model(12, false);
  const DynamicsEngine engine(m);
  const MatrixRM f = random_features(80), z0 = random_matrix(3, 12, 1.0f);
  const RolloutResult once = rollout(m, f, 1, 80, z0, Gains{0.5, 2.0, 1.0});
  for (int i = 0; i < 3; ++i) EXPECT_EQ(engine.rollout(f, 1, 80, z0, Gains{0.5, 2.0, 1.0}).z, once.z);
  DynamicsModel broken = m;
  broken.z_ref[0] = std::nanf("");
  EXPECT_THROW(DynamicsEngine{broken}, Error);
  DynamicsEngine groups(m);
  EXPECT_THROW(groups.set_joint_groups({{"head", {"a"}}}), Error);
  EXPECT_TRUE(groups.model().joint_groups.empty());
}

TEST(Rollout, ReportsTheFrameWhereTheStateBlewUp) {
  // Damping far beyond the stable range: v grows by a factor ~5e13 a frame, so float32
  // overflows at frame 3 (1e13, 5e26, then 3e40).
  DynamicsModel m = small_model(4, true, {1.0f, -30.0f, 5.0f, -30.0f});
  for (int threads : {1, 2}) {
    try {
      rollout(m, random_features(100), 1, 100, MatrixRM(m.z_ref.transpose().replicate(3, 1)), Gains{}, threads);
      FAIL() << "diverged silently";
    } catch (const NonFiniteError& e) {
      EXPECT_EQ(e.frame, 3);
      EXPECT_EQ(e.batch, 0);
      EXPECT_NE(std::string(e.what()).find("frame 3 of batch row 0"), std::string::npos) << e.what();
    }
  }
  // With no pose force and a start at rest nothing moves, so the same model is fine.
  EXPECT_NO_THROW(rollout(m, random_features(100), 1, 100, m.z_ref.transpose(), Gains{0.0, 1.0, 1.0}));
}

TEST(Rollout, RejectsBadInputs) {
  const DynamicsModel m = small_model(4, false);
  MatrixRM f = random_features(10);
  const MatrixRM z0 = m.z_ref.transpose();
  EXPECT_THROW(rollout(m, f, 1, 11, z0, Gains{}), Error);
  EXPECT_THROW(rollout(m, f, 1, 10, MatrixRM::Zero(1, 3), Gains{}), Error);
  EXPECT_THROW(rollout(m, f, 2, 5, MatrixRM::Zero(3, 4), Gains{}), Error);
  // One initial state for two sequences starts both from it.
  const RolloutResult both = rollout(m, f, 2, 5, z0, Gains{});
  EXPECT_EQ(both.batch, 2);
  EXPECT_EQ(both.z.row(5), z0.row(0));
  f(7, 3) = std::numeric_limits<float>::infinity();
  try {
    rollout(m, f, 1, 10, z0, Gains{});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("frame 7"), std::string::npos) << e.what();
  }
  DynamicsModel broken = m;
  broken.nets[kMass].layers[1].weight.resize(3, 3);
  EXPECT_THROW(rollout(broken, random_features(3), 1, 3, z0, Gains{}), Error);
}

MatrixRM rounded_to_bf16(const MatrixRM& w) {
  return w.unaryExpr([](float x) { return from_bf16(to_bf16(x)); });
}

// Worst error of `layer` on random rows against double precision, in units of sum |x w|.
double relative_dense_error(const PackedDense& layer, const MatrixRM& w, int rows) {
  const MatrixRM x = random_matrix(rows, w.cols(), 1.0f);
  std::vector<float> y(std::size_t(rows) * layer.padded_out());
  layer.apply(x.data(), int(w.cols()), rows, y.data(), layer.padded_out());
  const Eigen::MatrixXd exact = x.cast<double>() * w.cast<double>().transpose();
  const Eigen::MatrixXd scale = x.cast<double>().cwiseAbs() * w.cast<double>().cwiseAbs().transpose();
  double worst = 0;
  for (int r = 0; r < rows; ++r)
    for (int o = 0; o < w.rows(); ++o)
      worst = std::max(worst, std::abs(y[std::size_t(r) * layer.padded_out() + o] - exact(r, o)) / scale(r, o));
  return worst;
}

TEST(DenseKernel, StaysWithinItsPrecisionForAnyWeights) {
  test::for_each_isa([&](Isa) {
    // Arbitrary fp32 weights are used as two bf16 parts (about 16 significant bits); 8 rows or
    // more may run on AMX tiles, which split the inputs the same way.
    const MatrixRM w = random_matrix(128, 257, 1.0f);
    const PackedDense layer(w, 0, 257, Eigen::VectorXf::Zero(128));
    EXPECT_FALSE(layer.exact_bf16());
    EXPECT_EQ(layer.weight_bytes(), 2 * sizeof(std::uint16_t) * 128 * 288);  // inputs padded to whole tiles
    for (int rows : {1, 3, 8, 16, 19}) EXPECT_LT(relative_dense_error(layer, w, rows), 2e-5) << rows;
  });
}

TEST(DenseKernel, KeepsTheLargestWeightsFinite) {
  test::for_each_isa([&](Isa) {
    // FLT_MAX rounds to infinity in bf16; the packing must not turn it into inf - inf.
    MatrixRM w(1, 3);
    w << std::numeric_limits<float>::max(), -std::numeric_limits<float>::max(), 1.0f;
    const PackedDense layer(w, 0, 3, Eigen::VectorXf::Zero(1));
    const float x[3] = {0.5f, 0.25f, 1.0f};
    float y[16];
    layer.apply(x, 3, 1, y, 16);
    EXPECT_NEAR(y[0], 0.25 * double(std::numeric_limits<float>::max()), 1e-5 * double(std::numeric_limits<float>::max()));
  });
}

TEST(DenseKernel, UsesBf16WeightsExactlyAtHalfTheBytes) {
  test::for_each_isa([&](Isa) {
    const MatrixRM w = rounded_to_bf16(random_matrix(128, 257, 1.0f));
    const PackedDense layer(w, 0, 257, Eigen::VectorXf::Zero(128));
    EXPECT_TRUE(layer.exact_bf16());
    EXPECT_EQ(layer.weight_bytes(), sizeof(std::uint16_t) * 128 * 288);
    // Under 8 rows the products are fp32 products of the exact weights: only fp32 rounding.
    for (int rows : {1, 2, 5, 7}) EXPECT_LT(relative_dense_error(layer, w, rows), 1e-6) << rows;
    for (int rows : {8, 16, 19}) EXPECT_LT(relative_dense_error(layer, w, rows), 2e-5) << rows;
  });
}

TEST(DenseKernel, ChainsLayersThroughTheirActivations) {
  test::for_each_isa([&](Isa) {
    // Two layers fed one into the other in the form the second reads (bf16 parts on AMX), the
    // first with GELU, the second with softplus: against double
    // precision. 40 outputs make a last block of 16 columns, so the second layer's padding inputs
    // must come out zero (not merely finite: padding weights are zero, but 0 x inf is not), even
    // where a wider layer wrote infinities before (on AMX, from 8 rows; fp32 rows are zeroed when
    // held); the second layer starts from given rows rather than its bias.
    const MatrixRM w1 = random_matrix(40, 37, 0.3f), w2 = random_matrix(24, 40, 0.3f);
    const Eigen::VectorXf b1 = random_matrix(40, 1, 0.1f);
    const PackedDense first(w1, 0, 37, b1), second(w2, 0, 40, Eigen::VectorXf());
    const PackedDense wider(random_matrix(64, 37, 0.3f), 0, 37,
                            Eigen::VectorXf::Constant(64, std::numeric_limits<float>::infinity()));
    for (int rows : {3, 8, 16, 19}) {
      const MatrixRM x = random_matrix(rows, 37, 1.0f), start = random_matrix(rows, second.padded_out(), 0.5f);
      DenseInput in, hidden;
      in.prepare(x.data(), 37, rows, 37);
      hidden.hold(rows, wider.out());
      wider.apply(in, wider.bias(), 0, Activation::kNone, hidden);
      hidden.hold(rows, first.out());
      first.apply(in, first.bias(), 0, Activation::kGelu, hidden);
      std::vector<float> y(std::size_t(rows) * second.padded_out());
      second.apply(hidden, start.data(), second.padded_out(), Activation::kSoftplus, y.data(), second.padded_out());
      amx_release();
      Eigen::MatrixXd h = (x.cast<double>() * w1.cast<double>().transpose()).rowwise() + b1.cast<double>().transpose();
      h = h.unaryExpr([](double v) { return 0.5 * v * (1 + std::erf(v / std::sqrt(2.0))); });
      const Eigen::MatrixXd pre = h * w2.cast<double>().transpose() + start.cast<double>().leftCols(24);
      for (int r = 0; r < rows; ++r)
        for (int o = 0; o < 24; ++o)
          ASSERT_NEAR(y[std::size_t(r) * second.padded_out() + o], std::log1p(std::exp(pre(r, o))), 1e-4)
              << rows << " " << r << " " << o;
    }
  });
}

// Every path's rollout within the kernels' precision of the portable one, on bf16 weights (as
// Drape's trainer leaves them) and on arbitrary ones, at one row and at 16 (where AMX takes over).
TEST(DenseKernel, EveryInstructionSetPathRollsOutAlike) {
  DynamicsModel m = small_model(24, false);
  for (bool bf16 : {false, true}) {
    if (bf16)
      for (ForceNet& net : m.nets)
        for (Dense& d : net.layers) d.weight = rounded_to_bf16(d.weight);
    const DynamicsEngine engine(m);
    const MatrixRM f = random_features(120), z0 = random_matrix(16, 24, 1.0f);
    std::vector<RolloutResult> results;
    test::for_each_isa([&](Isa isa) {
      EXPECT_NE(dense_layers_path().find(isa_name(std::min(isa, Isa::kAvx512))), std::string::npos) << dense_layers_path();
      results.push_back(engine.rollout(f, 1, 120, z0, Gains{1.2, 0.8, 1.1}));
      const RolloutResult one = engine.rollout(f, 1, 120, z0.row(3), Gains{1.2, 0.8, 1.1});
      const double scale = results[0].z.cwiseAbs().maxCoeff();
      EXPECT_LT((results.back().z - results[0].z).cwiseAbs().maxCoeff(), 1e-4 * scale) << bf16;
      EXPECT_LT((one.z - results[0].z.middleRows(3 * 120, 120)).cwiseAbs().maxCoeff(), 1e-4 * scale) << bf16;
    });
  }
}

TEST(DenseKernel, Bf16RoundsToNearestEven) {
  EXPECT_EQ(to_bf16(1.0f), 0x3F80);
  EXPECT_EQ(from_bf16(0x3F80), 1.0f);
  EXPECT_EQ(to_bf16(std::bit_cast<float>(0x3F808000u)), 0x3F80);  // a tie goes to the even value
  EXPECT_EQ(to_bf16(std::bit_cast<float>(0x3F818000u)), 0x3F82);
  EXPECT_EQ(to_bf16(std::bit_cast<float>(0x3F808001u)), 0x3F81);
  EXPECT_EQ(to_bf16(-2.5f), 0xC020);
}

TEST(DenseKernel, EngineReportsItsWeights) {
  DynamicsModel m = small_model(12, false);
  EXPECT_FALSE(DynamicsEngine(m).bf16_weights());
  const std::size_t bytes = DynamicsEngine(m).step_weight_bytes();
  for (ForceNet& net : m.nets)
    for (Dense& d : net.layers) d.weight = rounded_to_bf16(d.weight);
  EXPECT_TRUE(DynamicsEngine(m).bf16_weights());
  EXPECT_EQ(2 * DynamicsEngine(m).step_weight_bytes(), bytes);
}

TEST(DenseKernel, MatchesEigenForAnyShape) {
  test::for_each_isa([&](Isa) {
    for (int in : {1, 7, 96, 257})
      for (int out : {1, 15, 16, 17, 70, 128})
        for (int rows : {1, 2, 3, 4, 5, 9, 16}) {
          const MatrixRM w = random_matrix(out, in + 3, 1.0f);
          const Eigen::VectorXf b = random_matrix(out, 1, 1.0f);
          const PackedDense layer(w, 3, in, b);
          const MatrixRM x = random_matrix(rows, in, 1.0f);
          std::vector<float> y(std::size_t(rows) * layer.padded_out());
          layer.apply(x.data(), in, rows, y.data(), layer.padded_out());
          const MatrixRM expected = (x * w.rightCols(in).transpose()).rowwise() + b.transpose();
          for (int r = 0; r < rows; ++r)
            for (int o = 0; o < out; ++o)
              ASSERT_NEAR(y[std::size_t(r) * layer.padded_out() + o], expected(r, o), 1e-4 * std::sqrt(in)) << in << " " << out << " " << rows;
        }
  });
}
