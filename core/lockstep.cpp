#include "core/lockstep.h"

#include <sys/mman.h>
#include <ucontext.h>

#include <cstddef>
#include <memory>
#include <stdexcept>

namespace valverl::lockstep {

namespace {

// A training run's deepest stack (HDF5, yaml-cpp, torch::save) stays far below this; the
// pages are only committed when touched, and a guard page turns an overflow into a fault.
constexpr std::size_t kStackBytes = std::size_t{16} << 20;

struct Fiber {
  ucontext_t context{};
  void* stack = nullptr;
  std::function<void()> body;
  bool done = false;
  void (*call)(void*) = nullptr;  // the kernel call it waits on
  void* arg = nullptr;
  std::exception_ptr error;  // of the body, or of its last kernel call (rethrown in it)
  std::exception_ptr call_error;
};

struct Scheduler {
  ucontext_t main{};
  Fiber* current = nullptr;
};

thread_local Scheduler* scheduler = nullptr;
thread_local int marks = 0;

void trampoline() {
  Fiber* f = scheduler->current;
  try {
    f->body();
  } catch (...) {
    f->error = std::current_exception();
  }
  f->done = true;
  // Back to the scheduler for good (uc_link would do the same without the bookkeeping).
  swapcontext(&f->context, &scheduler->main);
}

}  // namespace

bool active() { return scheduler != nullptr && scheduler->current != nullptr; }

void mark_batched() { ++marks; }
int batched_marks() { return marks; }

namespace detail {
void defer(void (*call)(void*), void* arg) {
  Fiber* f = scheduler->current;
  f->call = call;
  f->arg = arg;
  swapcontext(&f->context, &scheduler->main);  // resumed after the pass ran the call
  if (f->call_error) std::rethrow_exception(std::exchange(f->call_error, nullptr));
}
}  // namespace detail

std::vector<std::exception_ptr> run(std::vector<std::function<void()>> bodies) {
  if (scheduler) throw std::logic_error("lockstep::run: already inside lockstep::run");
  std::vector<std::unique_ptr<Fiber>> fibers;
  Scheduler s;
  struct Reset {
    std::vector<std::unique_ptr<Fiber>>& fibers;
    ~Reset() {
      scheduler = nullptr;
      for (auto& f : fibers)
        if (f->stack) munmap(f->stack, kStackBytes);
    }
  } reset{fibers};
  for (auto& body : bodies) {
    auto f = std::make_unique<Fiber>();
    f->body = std::move(body);
    f->stack = mmap(nullptr, kStackBytes, PROT_READ | PROT_WRITE,
                    MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE | MAP_STACK, -1, 0);
    if (f->stack == MAP_FAILED) {
      f->stack = nullptr;
      throw std::runtime_error("lockstep::run: cannot map a fiber stack");
    }
    mprotect(f->stack, 4096, PROT_NONE);  // the guard page (stacks grow down)
    getcontext(&f->context);
    f->context.uc_stack.ss_sp = f->stack;
    f->context.uc_stack.ss_size = kStackBytes;
    f->context.uc_link = nullptr;
    makecontext(&f->context, trampoline, 0);
    fibers.push_back(std::move(f));
  }
  scheduler = &s;
  for (;;) {
    // Every live run to its next kernel call (or its end), in order.
    bool any = false;
    for (auto& f : fibers) {
      if (f->done) continue;
      s.current = f.get();
      swapcontext(&s.main, &f->context);
      s.current = nullptr;
      any = any || !f->done;
    }
    if (!any) break;
    // The pass: the waiting runs' calls, in the same order.
    for (auto& f : fibers) {
      if (f->done || !f->call) continue;
      try {
        f->call(f->arg);
      } catch (...) {
        f->call_error = std::current_exception();
      }
      f->call = nullptr;
    }
  }
  std::vector<std::exception_ptr> errors;
  for (auto& f : fibers) errors.push_back(f->error);
  return errors;
}

}  // namespace valverl::lockstep
