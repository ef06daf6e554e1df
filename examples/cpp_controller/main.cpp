// A fixed-rate control loop that scores every step with a learned r4 reward.
//
//   cargo run --release -- demo                 # trains r4-demo/model.r4 (two-link arm)
//   make -C examples/cpp_controller && examples/cpp_controller/cpp_controller r4-demo/model.r4
//
// The loop runs at 500 Hz with std::this_thread::sleep_until deadlines. Each
// tick builds the observation of a simulated plant, picks an action, and
// calls Model::try_reward (no allocation, no exceptions on the hot path); the
// reward, its ensemble spread and the per-call latency are reported at the end.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>
#include <vector>

#include "r4.hpp"

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s MODEL.r4 [ticks]\n", argv[0]);
    return 2;
  }
  const int ticks = argc > 2 ? std::atoi(argv[2]) : 1000;
  auto loaded = r4::Model::try_from_file(argv[1]);
  if (!loaded) {
    std::fprintf(stderr, "cannot load %s: %s\n", argv[1], loaded.message());
    return 1;
  }
  const r4::Model& model = loaded.value;
  const r4_model_info info = model.info();
  std::printf("model: %zu obs + %zu act, %zu member(s), %zu hidden layer(s)\n", info.obs_dim, info.act_dim,
              info.members, info.hidden_layers);

  // Pre-allocate everything before the loop starts.
  std::vector<float> obs(info.obs_dim, 0.0f), act(info.act_dim, 0.0f);
  std::vector<double> latency_us;
  latency_us.reserve(static_cast<std::size_t>(ticks));
  double total = 0.0, worst_spread = 0.0;
  int errors = 0;

  using clock = std::chrono::steady_clock;
  const auto period = std::chrono::microseconds(2000);  // 500 Hz
  auto deadline = clock::now();
  for (int t = 0; t < ticks; t++) {
    // A toy plant: joint angles oscillating towards a target.
    const float phase = 0.01f * static_cast<float>(t);
    for (std::size_t i = 0; i < obs.size(); i++) obs[i] = std::sin(phase + 0.3f * static_cast<float>(i));
    for (std::size_t i = 0; i < act.size(); i++) act[i] = 0.5f * std::cos(phase * 2.0f + static_cast<float>(i));

    const auto t0 = clock::now();
    const auto r = model.try_reward(obs, act);
    const auto t1 = clock::now();
    latency_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    if (!r) {
      errors++;
    } else {
      total += r.value;
    }
    if (info.members > 1 && t % 100 == 0) {
      const auto [mean, spread] = model.reward_ensemble(obs, act);
      (void)mean;
      worst_spread = std::max(worst_spread, static_cast<double>(spread));
    }
    deadline += period;
    std::this_thread::sleep_until(deadline);
  }
  std::sort(latency_us.begin(), latency_us.end());
  const auto pct = [&](double p) { return latency_us[static_cast<std::size_t>(p * (latency_us.size() - 1))]; };
  std::printf("%d ticks at 500 Hz: return %.3f, %d error(s), ensemble spread up to %.4f\n", ticks, total, errors,
              worst_spread);
  std::printf("r4_reward latency: median %.2f us, p99 %.2f us, max %.2f us\n", pct(0.5), pct(0.99), pct(1.0));
  return errors ? 1 : 0;
}
