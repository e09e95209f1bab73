// Lockstep: several runs (seeds) in one thread, each on its own fiber, whose kernel calls
// are gathered into one pass over all of them (`valverl train --seeds ... --batched`).
//
//   lockstep::run({[&] { train(seed0...); }, [&] { train(seed1...); }, ...});
//
// Each body runs unchanged, on its own stack, until it reaches a kernel call wrapped in
// lockstep::kernel(f) (the fast TD3 networks wrap theirs: agents/td3_fast.cpp). There it
// waits; when every live run waits, the pass runs all their calls, run by run in the order
// the bodies were given, and every run continues to its next call:
//
//   round:  run 0 ... run S-1 advance to their next kernel call   (env steps, replay, logs)
//           pass: call of run 0, call of run 1, ..., call of run S-1
//
// A run's own arithmetic is exactly that of the same body alone (a call touches only its
// run's weights and buffers, and nothing else is shared), so each run equals its single run
// bit for bit; one thread, so nothing races (HDF5, LibTorch's generator) between the calls.
// Outside lockstep::run, kernel(f) is f().
#pragma once

#include <exception>
#include <functional>
#include <type_traits>
#include <utility>
#include <vector>

namespace valverl::lockstep {

// Runs the bodies to completion as described above. Returns one entry per body: null, or
// the exception that ended it (the others carry on).
std::vector<std::exception_ptr> run(std::vector<std::function<void()>> bodies);

// True on a lockstep fiber.
bool active();

// Marks the calling run as batched (its networks' calls go through kernel()); a body that
// never marks itself runs, but on its own, so run() callers check batched_runs().
void mark_batched();
// How many calls of mark_batched() this thread has seen (a probe before run()).
int batched_marks();

namespace detail {
void defer(void (*call)(void*), void* arg);
}

// f() now, or, on a lockstep fiber, in the next pass over all runs (the caller waits).
template <class F>
void kernel(F&& f) {
  if (!active()) {
    f();
    return;
  }
  using Fn = std::remove_reference_t<F>;
  detail::defer([](void* p) { (*static_cast<Fn*>(p))(); }, &f);
}

}  // namespace valverl::lockstep
