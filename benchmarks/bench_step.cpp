// Benchmark of Controller::step (the real-time path) with 1, 3, 10 and 100 obstacles, for the
// presets "paper" (the paper's method with this benchmark's limits), "robust" and "safe" of the
// shipped paper scenario (python/safetrack/data/paper.toml, read when the benchmark starts, so a
// preset's parameters live in that file only).
//
// Two measurements per obstacle count:
//  * Google Benchmark (mean over many iterations, repetitions give median/stddev);
//  * a percentile harness: each step timed on its own with steady_clock along a closed-loop run
//    of the paper's reference (plant integrated between timed calls, untimed), minus the median
//    cost of an empty timed region, reporting median, p99 and max in microseconds. The timed
//    region is Controller::step alone: the reference's sample (the caller's trajectory, here the
//    sinusoid's sin and cos) is taken before it. A second pass times the sample and the step
//    together (the last column; what this harness timed before 2026-12-22).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "safetrack/io/scenario_file.hpp"
#include "safetrack/safetrack.hpp"

#include <fstream>
#include <sstream>
#include <string>

namespace {

using namespace safetrack;

// Obstacles scattered around the paper's reference, a few near the path so the filter acts.
std::vector<Obstacle> make_obstacles(std::size_t n) {
  std::vector<Obstacle> obs;
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> ux(0.0, 150.0), uy(-25.0, 25.0);
  const Sinusoid ref;
  for (std::size_t k = 0; k < n; ++k) {
    Obstacle o;
    if (k < 3) {
      const Vec2 fixed[3] = {Vec2(40, 5), Vec2(70, -10), Vec2(170, 0)};
      o.position = fixed[k];
      if (k == 2) o.velocity = Vec2(-0.2, 0.0);
    } else {
      const double x = ux(rng);
      o.position = ref.sample(2.0 * x).position + Vec2(0.0, uy(rng));
    }
    o.radius = 1.5;
    o.margin = 2.5;
    o.beta = 1.0;
    obs.push_back(o);
  }
  return obs;
}

ControllerParams bench_params() {
  ControllerParams p;
  p.perf_1.delta_l = 0.2;  // keeps the e1 funnel off zero so long runs stay valid
  p.u_max = 3.0;
  p.w_max = 2.0;
  return p;
}

// The benchmarked presets: [0] the paper's method with this benchmark's limits, [1] "robust",
// [2] "safe" of the shipped paper scenario.
const char* const kPresetNames[3] = {"paper", "robust", "safe"};

const std::vector<ControllerParams>& presets() {
  static const std::vector<ControllerParams> all = [] {
    std::ifstream in(SAFETRACK_PAPER_TOML);
    if (!in) {
      std::fprintf(stderr, "cannot read %s\n", SAFETRACK_PAPER_TOML);
      std::exit(2);
    }
    std::stringstream text;
    text << in.rdbuf();
    const io::ScenarioFile file = io::parse_scenario(text.str(), SAFETRACK_PAPER_TOML);
    std::vector<ControllerParams> out{bench_params()};
    for (const char* name : {"robust", "safe"}) {
      const ControllerParams* p = file.preset(name);
      if (p == nullptr) {
        std::fprintf(stderr, "%s has no preset %s\n", SAFETRACK_PAPER_TOML, name);
        std::exit(2);
      }
      out.push_back(*p);
      out.back().max_obstacles = std::max<std::size_t>(out.back().max_obstacles, 128);
    }
    return out;
  }();
  return all;
}

struct Loop {
  Controller ctrl;
  std::vector<Obstacle> obs, now;
  Sinusoid ref;
  Pose pose{-10.0, -8.0, kPi / 2};
  double t = 0.0, dt = 1e-3;

  explicit Loop(std::size_t n, std::size_t preset = 0)
      : ctrl(presets().at(preset)), obs(make_obstacles(n)), now(obs) {
    restart();
  }
  void restart() {
    t = 0.0;
    pose = Pose{-10.0, -8.0, kPi / 2};
    ctrl.reset(t, pose, ref.sample(t), now);
  }
  void move() {
    for (std::size_t k = 0; k < obs.size(); ++k) now[k].position = obs[k].position_at(t);
  }
  Command step() {
    const Command c = ctrl.step(t, pose, ref.sample(t), now, dt);
    return c;
  }
  void plant(const Command& c) {
    pose = integrate_rk4(pose, c.u, c.w, dt);
    t += dt;
    if ((c.status & status::guarantee_lost) || t > 280.0) restart();
  }
};

// Step + plant + obstacle motion per iteration (PauseTiming costs more than a step; the
// percentile harness below times the step alone).
void BM_StepWithPlant(benchmark::State& state) {
  const auto preset = static_cast<std::size_t>(state.range(0));
  state.SetLabel(kPresetNames[preset]);
  Loop loop(static_cast<std::size_t>(state.range(1)), preset);
  for (auto _ : state) {
    loop.move();
    const Command c = loop.step();
    benchmark::DoNotOptimize(c);
    loop.plant(c);
  }
}

void BM_Filter(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  AngularSpeedFilter f(n);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g;
  std::vector<double> a(n), b(n);
  for (std::size_t k = 0; k < n; ++k) {
    a[k] = g(rng);
    b[k] = std::abs(g(rng)) + 0.1;
  }
  double w = 0.3;
  for (auto _ : state) {
    const FilterResult r = f.solve(w, a.data(), b.data(), n, 2.0);
    benchmark::DoNotOptimize(r);
    w = -w;
  }
}

// The exact two-variable filter (joint_filter.hpp) alone: random rows that all hold at (0, 0),
// a target outside several of them (alternating sign), box |u| <= 3, |w| <= 2.
void BM_JointFilter(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  JointFilterConfig cfg;
  cfg.capacity = n;
  cfg.u_max = 3.0;
  cfg.w_max = 2.0;
  JointFilter f(cfg);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g;
  std::vector<double> au(n), aw(n), b(n);
  for (std::size_t k = 0; k < n; ++k) {
    au[k] = g(rng);
    aw[k] = g(rng);
    b[k] = std::abs(g(rng)) + 0.1;
  }
  double u = 2.5, w = 0.3;
  for (auto _ : state) {
    const JointFilterResult r = f.solve(u, w, au.data(), aw.data(), b.data(), n);
    benchmark::DoNotOptimize(r);
    u = -u;
    w = -w;
  }
}

// The joint CBF rows (cbf_joint.hpp) of the benchmark's obstacle field plus the filter, at
// poses along the reference (what a controller step with the joint filter adds).
void BM_JointRowsAndFilter(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const std::vector<Obstacle> obs = make_obstacles(n);
  JointFilterConfig cfg;
  cfg.capacity = n;
  cfg.u_max = 3.0;
  cfg.w_max = 2.0;
  JointFilter f(cfg);
  std::vector<double> au(n), aw(n), b(n);
  const Sinusoid ref;
  std::vector<Pose> poses;
  for (int i = 0; i < 64; ++i) {
    const ReferenceSample s = ref.sample(5.0 * i);
    poses.push_back(Pose{s.position.x(), s.position.y() + 3.0, std::atan2(s.velocity.y(), s.velocity.x())});
  }
  std::size_t i = 0;
  for (auto _ : state) {
    const Pose& p = poses[i++ & 63];
    const double c = std::cos(p.phi), s = std::sin(p.phi);
    for (std::size_t k = 0; k < n; ++k) {
      const JointCbfRow r = detail::cbf_joint_row_impl(p.x, p.y, c, s, obs[k], 0.5);
      au[k] = r.a_u;
      aw[k] = r.a_w;
      b[k] = r.b;
    }
    const JointFilterResult r = f.solve(2.0, 0.3, au.data(), aw.data(), b.data(), n);
    benchmark::DoNotOptimize(r);
  }
}

BENCHMARK(BM_StepWithPlant)->ArgsProduct({{0, 1, 2}, {1, 3, 10, 100}})->ArgNames({"preset", "obstacles"});
BENCHMARK(BM_Filter)->Arg(1)->Arg(3)->Arg(10)->Arg(100);
BENCHMARK(BM_JointFilter)->Arg(1)->Arg(3)->Arg(10)->Arg(100);
BENCHMARK(BM_JointRowsAndFilter)->Arg(1)->Arg(3)->Arg(10)->Arg(100);

using Clock = std::chrono::steady_clock;

double percentile(std::vector<double>& v, double p) {
  const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1)));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(i), v.end());
  return v[i];
}

void percentile_report(std::size_t samples) {
  // Cost of an empty timed region (subtracted).
  std::vector<double> empty(samples);
  for (auto& e : empty) {
    const auto a = Clock::now();
    benchmark::ClobberMemory();
    const auto b = Clock::now();
    e = std::chrono::duration<double, std::micro>(b - a).count();
  }
  const double overhead = percentile(empty, 0.5);
  std::printf("\nPer-call step() latency, %zu timed calls each along a closed-loop run\n", samples);
  std::printf("(steady_clock, median empty-region cost %.3f us subtracted)\n", overhead);
  std::printf("%8s %10s %12s %12s %12s %18s\n", "preset", "obstacles", "median_us", "p99_us",
              "max_us", "with_sample_med_us");
  for (std::size_t preset = 0; preset < 3; ++preset)
  for (std::size_t n : {1, 3, 10, 100}) {
    // pass 0: Controller::step alone; pass 1: the reference's sample and the step
    double stats[2][3] = {};
    for (int pass = 0; pass < 2; ++pass) {
      Loop loop(n, preset);
      std::vector<double> us(samples);
      for (std::size_t i = 0; i < 2000; ++i) loop.plant(loop.step());  // warm-up
      for (auto& x : us) {
        loop.move();
        Clock::time_point a, b;
        Command c;
        if (pass == 0) {
          const ReferenceSample rs = loop.ref.sample(loop.t);
          benchmark::DoNotOptimize(rs);
          a = Clock::now();
          c = loop.ctrl.step(loop.t, loop.pose, rs, loop.now, loop.dt);
          benchmark::DoNotOptimize(c);
          b = Clock::now();
        } else {
          a = Clock::now();
          c = loop.step();
          benchmark::DoNotOptimize(c);
          b = Clock::now();
        }
        x = std::max(0.0, std::chrono::duration<double, std::micro>(b - a).count() - overhead);
        loop.plant(c);
      }
      std::vector<double> copy = us;
      stats[pass][0] = percentile(copy, 0.5);
      stats[pass][1] = percentile(copy, 0.99);
      stats[pass][2] = *std::max_element(us.begin(), us.end());
    }
    std::printf("%8s %10zu %12.3f %12.3f %12.3f %18.3f\n", kPresetNames[preset], n, stats[0][0],
                stats[0][1], stats[0][2], stats[1][0]);
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::size_t samples = 200000;
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    if (std::sscanf(argv[i], "--samples=%zu", &samples) == 1) continue;
    rest.push_back(argv[i]);
  }
  int n = static_cast<int>(rest.size());
  benchmark::Initialize(&n, rest.data());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  percentile_report(samples);
  return 0;
}
