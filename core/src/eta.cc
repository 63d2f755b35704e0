#include "sltune/core/eta.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>

#include "numbers.h"

namespace sltune::core {
namespace {

bool IsTime(double seconds) {
  return std::isfinite(seconds) && seconds >= 0 && seconds <= EtaEstimator::kMaxSeconds;
}

// Whether iteration `index` ran a phase scheduled every `interval`.
bool RanPhase(int index, int interval, double seconds) {
  return seconds > 0 || (interval > 0 && index % interval == 0);
}

double MeanOf(const std::deque<std::pair<int, double>>& samples) {
  double sum = 0;
  for (const auto& sample : samples) sum += sample.second;
  return sum / static_cast<double>(samples.size());
}

int WindowFor(const EtaSchedule& schedule) {
  const std::int64_t eval = std::max(schedule.eval_interval, 0);
  const std::int64_t checkpoint = std::max(schedule.checkpoint_interval, 0);
  const std::int64_t floor = std::max<std::int64_t>(32, 2 * std::max(eval, checkpoint));
  const std::int64_t capped = std::min<std::int64_t>(floor, EtaEstimator::kMaxWindow);
  std::int64_t period = 0;  // the spikes' common period; 0 = no spikes
  for (const std::int64_t interval : {eval, checkpoint})
    if (interval > 0) period = period == 0 ? interval : std::lcm(period, interval);
  if (period == 0) return static_cast<int>(capped);
  const std::int64_t whole = (floor + period - 1) / period * period;
  return static_cast<int>(whole <= EtaEstimator::kMaxWindow ? whole : capped);
}

}  // namespace

EtaEstimator::EtaEstimator(const EtaSchedule& schedule)
    : schedule_(schedule), window_(WindowFor(schedule)) {}

void EtaEstimator::Trim(Samples& samples, bool keep_latest) const {
  const std::size_t keep = keep_latest ? 1 : 0;
  while (samples.size() > keep && samples.front().first <= last_index_ - window_)
    samples.pop_front();
}

void EtaEstimator::Add(int index, double wall_s, double jacobian_s, double ground_truth_s) {
  if (index < 0 || index >= schedule_.total_iterations || index <= last_index_) return;
  last_index_ = index;
  if (IsTime(wall_s) && IsTime(jacobian_s) && IsTime(ground_truth_s)) {
    // A phase timed by another clock may exceed the tick by a hair.
    base_.emplace_back(index, std::max(0.0, wall_s - jacobian_s - ground_truth_s));
    if (RanPhase(index, schedule_.jacobian_interval, jacobian_s))
      jacobian_.emplace_back(index, jacobian_s);
    if (RanPhase(index, schedule_.ground_truth_interval, ground_truth_s))
      ground_truth_.emplace_back(index, ground_truth_s);
  }
  for (Samples* samples : {&base_, &jacobian_, &ground_truth_})
    Trim(*samples, /*keep_latest=*/true);
}

double EtaEstimator::SecondsLeft() const {
  const int done = last_index_ + 1;
  const int remaining = schedule_.total_iterations - done;
  if (last_index_ < 0 || remaining <= 0 || base_.empty()) return 0;
  double seconds = remaining * MeanOf(base_);
  const auto add_phase = [&](int interval, const Samples& samples) {
    const std::int64_t scheduled =
        interval > 0 ? Multiples(done, schedule_.total_iterations, interval) : 0;
    if (scheduled == 0) return true;
    if (samples.empty()) return false;  // still to run, never timed
    seconds += static_cast<double>(scheduled) * MeanOf(samples);
    return true;
  };
  if (!add_phase(schedule_.jacobian_interval, jacobian_) ||
      !add_phase(schedule_.ground_truth_interval, ground_truth_))
    return 0;
  return std::isfinite(seconds) ? seconds : 0;
}

}  // namespace sltune::core
