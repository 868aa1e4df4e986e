// Real-time contract: Controller::step (and evaluate, and the filter) allocate nothing after
// construction. The global operator new/delete are replaced in this translation unit (for the
// whole test binary); they count only while g_counting is set, so the rest of the suite and
// doctest itself are unaffected.
#include <doctest/doctest.h>

#include <safetrack/safetrack.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <string>
#include <vector>

#include "test_config.hpp"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<std::size_t> g_news{0};
std::atomic<std::size_t> g_deletes{0};

void* counted_alloc(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_news.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(n == 0 ? 1 : n);
}
void* counted_aligned_alloc(std::size_t n, std::align_val_t al) {
  if (g_counting.load(std::memory_order_relaxed)) g_news.fetch_add(1, std::memory_order_relaxed);
  const std::size_t a = std::max(static_cast<std::size_t>(al), sizeof(void*));
  void* p = nullptr;
  if (posix_memalign(&p, a, n == 0 ? a : n) != 0) return nullptr;
  return p;
}
#if defined(__GNUC__)
__attribute__((noinline))  // keeps GCC's -Wmismatched-new-delete from seeing free() behind delete
#endif
void counted_free(void* p) noexcept {
  if (p == nullptr) return;
  if (g_counting.load(std::memory_order_relaxed)) g_deletes.fetch_add(1, std::memory_order_relaxed);
  std::free(p);
}

// Counts allocations between construction and destruction.
struct AllocationCounter {
  AllocationCounter() {
    g_news = 0;
    g_deletes = 0;
    g_counting = true;
  }
  ~AllocationCounter() { g_counting = false; }
  std::size_t news() const { return g_news.load(); }
  std::size_t deletes() const { return g_deletes.load(); }
};
}  // namespace

void* operator new(std::size_t n) {
  void* p = counted_alloc(n);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void* operator new[](std::size_t n) {
  void* p = counted_alloc(n);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return counted_alloc(n); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return counted_alloc(n); }
void* operator new(std::size_t n, std::align_val_t a) {
  void* p = counted_aligned_alloc(n, a);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void* operator new[](std::size_t n, std::align_val_t a) {
  void* p = counted_aligned_alloc(n, a);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void* operator new(std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  return counted_aligned_alloc(n, a);
}
void* operator new[](std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  return counted_aligned_alloc(n, a);
}
void operator delete(void* p) noexcept { counted_free(p); }
void operator delete[](void* p) noexcept { counted_free(p); }
void operator delete(void* p, std::size_t) noexcept { counted_free(p); }
void operator delete[](void* p, std::size_t) noexcept { counted_free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { counted_free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { counted_free(p); }
void operator delete(void* p, std::align_val_t) noexcept { counted_free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { counted_free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { counted_free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { counted_free(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { counted_free(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { counted_free(p); }

using namespace safetrack;

namespace {

Obstacle obstacle(Vec2 p, Vec2 v, double R) {
  Obstacle o;
  o.position = p;
  o.velocity = v;
  o.radius = R;
  o.margin = 0.5;
  o.beta = 1.0;
  return o;
}

// n obstacles along the paper's reference over t in [0, 100] s, a few metres off it.
std::vector<Obstacle> make_obstacles(std::size_t n, std::mt19937_64& g) {
  std::vector<Obstacle> obs;
  obs.reserve(n);
  const Sinusoid ref{};
  for (std::size_t k = 0; k < n; ++k) {
    const Vec2 c = ref.sample(st_test::uniform(g, 0.0, 100.0)).position +
                   Vec2(st_test::uniform(g, -6, 6), st_test::uniform(g, -6, 6));
    obs.push_back(obstacle(c, st_test::coin(g) ? Vec2::Zero() : Vec2(st_test::uniform(g, -1, 1), st_test::uniform(g, -1, 1)),
                           st_test::uniform(g, 0.2, 2.0)));
  }
  return obs;
}

}  // namespace

TEST_CASE("no allocation: the counter itself works") {
  std::size_t news = 0, deletes = 0;
  {
    AllocationCounter counter;
    std::vector<double>* v = new std::vector<double>(100);
    delete v;
    news = counter.news();
    deletes = counter.deletes();
  }
  CHECK(news == 2);  // the vector object and its buffer
  CHECK(deletes == 2);
  {
    AllocationCounter counter;
    std::string s(1000, 'x');  // beyond any small-string buffer
    news = counter.news();
  }
  CHECK(news >= 1);
}

TEST_CASE("no allocation: Controller::step with 3 and 100 obstacles allocates nothing after construction") {
  auto g = st_test::rng(501);
  const std::size_t steps = st_test::scaled(100, 2000);
  for (std::size_t n_obs : {std::size_t{3}, std::size_t{100}}) {
    for (Method method : {Method::proposed, Method::inflexible, Method::no_filter, Method::safe}) {
      INFO("n_obs " << n_obs << ", method " << static_cast<int>(method));
      ControllerParams P;
      P.method = method;
      P.w_max = 2.0;
      P.u_max = 5.0;
      if (method == Method::safe) {  // the safe preset's own settings, a declared noise and delay
        P.cos_e2_min = 0.5;
        P.tau_scale = {0.0, 0.0, 0.0, 0.0};
        P.position_noise = 0.01;
        P.heading_noise = 0.01;
        P.sensing_delay = 0.02;
      }
      const std::vector<Obstacle> obs = make_obstacles(n_obs, g);
      const std::vector<Obstacle> too_many = make_obstacles(P.max_obstacles + 1, g);
      const Trajectory ref{Sinusoid{}};
      Pose pose{-10.0, -8.0, kPi / 2};
      // Inputs prepared before counting (random numbers are drawn outside the counted region).
      // The run covers t in [0, 100) s whatever the step count.
      const double dt = 100.0 / static_cast<double>(steps);
      std::vector<Pose> poses(steps);
      for (std::size_t k = 0; k < steps; ++k) {
        const double t = dt * static_cast<double>(k);
        const Vec2 pd = ref.sample(t).position;
        poses[k] = Pose{pd.x() + st_test::uniform(g, -8, 8), pd.y() + st_test::uniform(g, -8, 8),
                        st_test::uniform(g, -4, 4)};
        if (k % 97 == 5) poses[k] = Pose{pd.x(), pd.y(), 0.0};  // e1 = 0
        if (k % 89 == 7) poses[k].x = std::nan("");              // invalid input
      }
      Controller ctrl(P);
      ctrl.reset(0.0, pose, ref.sample(0.0), obs);
      std::uint32_t seen = 0;
      std::size_t news = 0, deletes = 0;
      {
        AllocationCounter counter;
        for (std::size_t k = 0; k < steps; ++k) {
          const double t = dt * static_cast<double>(k);
          const ReferenceSample r = ref.sample(t);
          const Command c = ctrl.step(t, poses[k], r, obs, dt);
          seen |= c.status;
          ctrl.evaluate(t, poses[k], r, obs);
          if (k % 50 == 0) seen |= ctrl.step(t, poses[k], r, too_many, dt).status;
        }
        news = counter.news();
        deletes = counter.deletes();
      }
      if (method == Method::safe) {
        // With a declared delay the safe law's errors are those of the pose predicted over it
        // (docs/safe_law.md#design-delay), which a pose at the reference does not put at e1 = 0:
        // the e1_floor branch is run again without the delay.
        ControllerParams Q = P;
        Q.sensing_delay = 0.0;
        Controller c2(Q);
        c2.reset(0.0, pose, ref.sample(0.0), obs);
        AllocationCounter counter;
        for (std::size_t k = 0; k < steps; ++k) {
          const double t = dt * static_cast<double>(k);
          seen |= c2.step(t, poses[k], ref.sample(t), obs, dt).status;
        }
        news += counter.news();
        deletes += counter.deletes();
      }
      INFO("status bits seen: " << status::to_string(seen));
      CHECK(news == 0);
      CHECK(deletes == 0);
      // The loop went through the interesting branches.
      if (method != Method::no_filter) CHECK((seen & status::filter_active) != 0u);
      // (With flexible bounds and 100 obstacles nearby eta grows large enough to hold every error.)
      if (method == Method::inflexible) CHECK((seen & status::bound_violation) != 0u);
      CHECK((seen & status::invalid_input) != 0u);
      CHECK((seen & status::too_many_obstacles) != 0u);
      CHECK((seen & status::e1_floor) != 0u);
      if (method == Method::proposed && n_obs == 100) CHECK((seen & status::filter_infeasible) != 0u);
      // The safe law re-orders the rows on an infeasible step (its allocation-free sort).
      if (method == Method::safe && n_obs == 100) CHECK((seen & status::filter_infeasible) != 0u);
    }
  }
}

TEST_CASE("no allocation: AngularSpeedFilter::solve within its capacity") {
  auto g = st_test::rng(502);
  AngularSpeedFilter filter(100);
  std::vector<double> a(100), b(100), viol(100);
  std::size_t news = 0;
  int infeasible = 0;
  {
    AllocationCounter counter;
    for (int rep = 0; rep < 2000; ++rep) {
      for (std::size_t k = 0; k < 100; ++k) {
        a[k] = st_test::uniform(g, -2, 2);
        b[k] = st_test::uniform(g, -5, 5);
      }
      const FilterResult r = filter.solve(st_test::uniform(g, -3, 3), a.data(), b.data(), 100, 4.0, viol.data());
      infeasible += !r.feasible;
    }
    news = counter.news();
  }
  CHECK(news == 0);
  CHECK(infeasible > 0);
}

TEST_CASE("no allocation: JointFilter::solve within its capacity, and beyond it") {
  auto g = st_test::rng(503);
  JointFilterConfig cfg;
  cfg.capacity = 100;
  cfg.q_u = 1.0 / 9.0;
  cfg.q_w = 0.25;
  cfg.u_max = 3.0;
  cfg.w_max = 2.0;
  JointFilter filter(cfg);
  std::vector<double> au(120), aw(120), b(120);
  std::vector<JointRowState> state(120);
  std::size_t news = 0;
  int infeasible = 0, overflow = 0;
  {
    AllocationCounter counter;
    for (int rep = 0; rep < 2000; ++rep) {
      const std::size_t n = rep % 10 == 0 ? 120 : 100;
      for (std::size_t k = 0; k < n; ++k) {
        au[k] = st_test::uniform(g, -2, 2);
        aw[k] = st_test::uniform(g, -2, 2);
        b[k] = st_test::uniform(g, -3, 5);
      }
      const JointFilterResult r = filter.solve(st_test::uniform(g, -4, 4), st_test::uniform(g, -3, 3), au.data(),
                                               aw.data(), b.data(), n, state.data());
      infeasible += !r.feasible;
      overflow += r.overflow;
    }
    news = counter.news();
  }
  CHECK(news == 0);
  CHECK(infeasible > 0);
  CHECK(overflow > 0);
}
