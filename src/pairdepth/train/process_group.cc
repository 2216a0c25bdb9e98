// The c10d process group: ProcessGroupGloo over a TCPStore, with every collective's failure
// turned into an InputError. Only this file includes c10d's headers (and needs
// -DUSE_C10D_GLOO, libgloo-dev).

#include "pairdepth/train/process_group.h"

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <mutex>
#include <sstream>
#include <string>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include "pairdepth/util/check.h"
#include "pairdepth/util/timer.h"

namespace pairdepth {

void DistributedOptions::Check() const {
  if (world_size < 1 || world_size > 4096) {
    THROW_INPUT_ERROR << "WORLD_SIZE / --world-size: need 1..4096, got " << world_size;
  }
  if (rank < 0 || rank >= world_size) {
    THROW_INPUT_ERROR << "RANK / --rank: need 0.." << world_size - 1 << " for a world of "
                      << world_size << ", got " << rank;
  }
  if (local_rank < 0) THROW_INPUT_ERROR << "LOCAL_RANK / --local-rank: need >= 0";
  if (master_port < 1 || master_port > 65535) {
    THROW_INPUT_ERROR << "MASTER_PORT / --master-port: need 1..65535, got " << master_port;
  }
  if (master_addr.empty()) THROW_INPUT_ERROR << "MASTER_ADDR / --master-addr: empty";
  if (backend != "auto" && backend != "gloo" && backend != "nccl") {
    THROW_INPUT_ERROR << "--dist-backend '" << backend << "': expected auto, gloo or nccl";
  }
  if (!(timeout_s > 0)) THROW_INPUT_ERROR << "--dist-timeout-s: need > 0";
}

namespace {

int EnvInt(const char* name, int fallback) {
  const char* v = std::getenv(name);
  if (v == nullptr || *v == '\0') return fallback;
  char* end = nullptr;
  const long x = std::strtol(v, &end, 10);
  if (*end != '\0') THROW_INPUT_ERROR << name << "='" << v << "': not an integer";
  return static_cast<int>(x);
}

}  // namespace

DistributedOptions DistributedOptions::FromEnvironment() {
  DistributedOptions o;
  o.world_size = EnvInt("WORLD_SIZE", o.world_size);
  o.rank = EnvInt("RANK", o.rank);
  o.local_rank = EnvInt("LOCAL_RANK", o.local_rank);
  o.master_port = EnvInt("MASTER_PORT", o.master_port);
  if (const char* a = std::getenv("MASTER_ADDR"); a != nullptr && *a != '\0') o.master_addr = a;
  return o;
}

Json DistributedOptions::ToJson() const {
  return {{"world_size", world_size}, {"backend", backend == "auto" ? "gloo" : backend}};
}

struct ProcessGroup::Impl {
  DistributedOptions options;
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> group;
  double seconds = 0;

  // Runs a collective; a failure (a peer gone, a timeout) is one InputError.
  template <typename Fn>
  void Run(const std::string& what, Fn&& fn,
           const std::string& hint =
               "another rank stopped, or did not answer within {T} s; "
               "rerun every rank with --resume") {
    const SteadyClock::time_point start = SteadyClock::now();
    try {
      fn();
    } catch (const std::exception& e) {
      std::string message = e.what();
      if (const size_t nl = message.find('\n'); nl != std::string::npos) message.resize(nl);
      std::string h = hint;
      if (const size_t at = h.find("{T}"); at != std::string::npos) {
        std::ostringstream t;
        t << options.timeout_s;
        h.replace(at, 3, t.str());
      }
      THROW_INPUT_ERROR << "distributed training, rank " << options.rank << " of "
                        << options.world_size << ": " << what << " failed (" << message
                        << "): " << h;
    }
    seconds += SecondsSince(start);
  }
};

ProcessGroup::ProcessGroup() : impl_(std::make_unique<Impl>()) {}
ProcessGroup::~ProcessGroup() = default;

std::unique_ptr<ProcessGroup> ProcessGroup::Join(const DistributedOptions& options,
                                                 const torch::Device& device) {
  options.Check();
  if (!options.enabled()) return nullptr;
  const std::string backend =
      options.backend == "auto" ? (device.is_cuda() ? "nccl" : "gloo") : options.backend;
  if (backend == "nccl") {
    THROW_INPUT_ERROR << "--dist-backend nccl: this LibTorch has no NCCL (Debian's libtorch-dev "
                         "is CPU-only); use --dist-backend gloo, or a LibTorch built with CUDA "
                         "and NCCL (docs/scaling.md)";
  }
  if (device.is_cuda()) {
    THROW_INPUT_ERROR << "--dist-backend gloo with --device cuda: pairdepth's Gloo group reduces "
                         "CPU tensors; train distributed on the CPU, or with NCCL";
  }
  // A peer that died leaves a closed socket; writing to it must fail the collective with an
  // error (EPIPE), not end this process silently with SIGPIPE.
  std::signal(SIGPIPE, SIG_IGN);
  std::unique_ptr<ProcessGroup> pg(new ProcessGroup());
  Impl& m = *pg->impl_;
  m.options = options;
  const auto timeout =
      std::chrono::milliseconds(static_cast<int64_t>(std::ceil(options.timeout_s * 1e3)));
  m.Run(
      "joining the group at " + options.master_addr + ":" + std::to_string(options.master_port),
      [&] {
        c10d::TCPStoreOptions so;
        so.port = static_cast<uint16_t>(options.master_port);
        so.isServer = options.rank == 0;
        so.numWorkers = options.world_size;
        so.timeout = timeout;
        m.store = c10::make_intrusive<c10d::TCPStore>(options.master_addr, so);
        auto go = c10d::ProcessGroupGloo::Options::create(timeout);
        // Bound to the address that reaches rank 0 (loopback for one machine).
        go->devices.push_back(options.master_addr == "127.0.0.1" ||
                                      options.master_addr == "localhost"
                                  ? c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1")
                                  : c10d::ProcessGroupGloo::createDefaultDevice());
        go->threads = 1;
        m.group = c10::make_intrusive<c10d::ProcessGroupGloo>(m.store, options.rank,
                                                              options.world_size, go);
      },
      "not every rank joined within {T} s; start all " + std::to_string(options.world_size) +
          " ranks with the same MASTER_ADDR and MASTER_PORT (rank 0 on MASTER_ADDR)");
  return pg;
}

int ProcessGroup::rank() const { return impl_->options.rank; }
int ProcessGroup::size() const { return impl_->options.world_size; }
double ProcessGroup::collective_seconds() const { return impl_->seconds; }

void ProcessGroup::AllReduceSum(std::vector<torch::Tensor>& tensors) {
  impl_->Run("an all-reduce", [&] {
    for (torch::Tensor& t : tensors) {
      std::vector<at::Tensor> one{t};
      impl_->group->allreduce(one)->wait();
    }
  });
}

struct GradientReducer::Impl {
  ProcessGroup* group = nullptr;
  std::vector<torch::Tensor> params;
  std::vector<unsigned> hooks;
  struct Bucket {
    std::vector<size_t> members;  // parameter indices
    torch::Tensor flat;           // their gradients, flattened, in member order
    size_t missing = 0;           // gradients not in yet this step
    c10::intrusive_ptr<c10d::Work> work;
  };
  std::vector<Bucket> buckets;
  std::vector<size_t> bucket_of, offset_of;  // per parameter
  std::vector<bool> got;                     // per parameter: its gradient is in
  size_t next_send = 0;                      // the first bucket not on the wire yet
  bool armed = false;
  size_t overlapped = 0;
  std::mutex mutex;

  // Sends every complete bucket from next_send on, in order (the lock held).
  void SendReady() {
    while (next_send < buckets.size() && buckets[next_send].missing == 0) {
      std::vector<at::Tensor> one{buckets[next_send].flat};
      buckets[next_send].work = group->impl_->group->allreduce(one);
      ++next_send;
    }
  }

  // The hook: parameter i's gradient of this backward pass.
  void OnGradient(size_t i, const torch::Tensor& grad) {
    std::lock_guard<std::mutex> lock(mutex);
    if (!armed) return;
    torch::NoGradGuard no_grad;
    Bucket& b = buckets[bucket_of[i]];
    torch::Tensor slot = b.flat.narrow(0, static_cast<int64_t>(offset_of[i]), params[i].numel());
    if (got[i]) {  // a second gradient of one backward pass (not made by autograd's engine)
      THROW_CHECK_MSG(!b.work, "a gradient came in after its bucket was sent");
      slot.add_(grad.reshape({-1}));
      return;
    }
    slot.copy_(grad.reshape({-1}));
    got[i] = true;
    --b.missing;
    SendReady();
  }
};

GradientReducer::GradientReducer(ProcessGroup* group, torch::nn::Module& module,
                                 size_t bucket_bytes)
    : impl_(std::make_unique<Impl>()) {
  THROW_CHECK(group != nullptr);
  Impl& m = *impl_;
  m.group = group;
  m.params = module.parameters();
  const size_t n = m.params.size();
  m.bucket_of.assign(n, 0);
  m.offset_of.assign(n, 0);
  m.got.assign(n, false);
  // Reverse order: backward produces the last layers' gradients first. Every rank builds
  // the same buckets from the same module.
  size_t bytes = 0;
  for (size_t k = n; k-- > 0;) {
    const size_t b = static_cast<size_t>(m.params[k].numel()) * sizeof(float);
    if (m.buckets.empty() || (!m.buckets.back().members.empty() && bytes + b > bucket_bytes)) {
      m.buckets.emplace_back();
      bytes = 0;
    }
    Impl::Bucket& bucket = m.buckets.back();
    m.bucket_of[k] = m.buckets.size() - 1;
    m.offset_of[k] = 0;
    for (size_t j : bucket.members) m.offset_of[k] += static_cast<size_t>(m.params[j].numel());
    bucket.members.push_back(k);
    bytes += b;
  }
  for (Impl::Bucket& bucket : m.buckets) {
    int64_t total = 0;
    for (size_t j : bucket.members) total += m.params[j].numel();
    bucket.flat = torch::zeros({total}, torch::kFloat32);
  }
  for (size_t k = 0; k < n; ++k) {
    Impl* impl = impl_.get();
    m.hooks.push_back(
        m.params[k].register_hook([impl, k](const torch::Tensor& g) { impl->OnGradient(k, g); }));
  }
}

GradientReducer::~GradientReducer() {
  for (size_t k = 0; k < impl_->params.size(); ++k) impl_->params[k].remove_hook(impl_->hooks[k]);
}

size_t GradientReducer::buckets() const { return impl_->buckets.size(); }
size_t GradientReducer::overlapped_buckets() const { return impl_->overlapped; }

void GradientReducer::Arm() {
  Impl& m = *impl_;
  std::lock_guard<std::mutex> lock(m.mutex);
  for (Impl::Bucket& b : m.buckets) {
    b.missing = b.members.size();
    b.work.reset();
  }
  std::fill(m.got.begin(), m.got.end(), false);
  m.next_send = 0;
  m.armed = true;
}

void GradientReducer::Finish() {
  Impl& m = *impl_;
  torch::NoGradGuard no_grad;
  {
    std::lock_guard<std::mutex> lock(m.mutex);
    THROW_CHECK_MSG(m.armed, "GradientReducer::Finish without Arm");
    m.armed = false;
    m.overlapped += m.next_send;
    // Parameters the loss did not reach take part as zeros.
    for (size_t k = 0; k < m.params.size(); ++k) {
      if (m.got[k]) continue;
      Impl::Bucket& b = m.buckets[m.bucket_of[k]];
      b.flat.narrow(0, static_cast<int64_t>(m.offset_of[k]), m.params[k].numel()).zero_();
      m.got[k] = true;
      --b.missing;
    }
    m.group->impl_->Run("the gradients' all-reduce", [&] { m.SendReady(); });
  }
  m.group->impl_->Run("the gradients' all-reduce", [&] {
    for (Impl::Bucket& b : m.buckets) b.work->wait();
  });
  for (const Impl::Bucket& b : m.buckets) {
    for (size_t k : b.members) {
      torch::Tensor& p = m.params[k];
      const torch::Tensor g =
          b.flat.narrow(0, static_cast<int64_t>(m.offset_of[k]), p.numel()).view(p.sizes());
      if (p.grad().defined()) {
        p.mutable_grad().copy_(g);
      } else {
        p.mutable_grad() = g.clone();
      }
    }
  }
}

std::vector<double> ProcessGroup::SumOverRanks(const std::vector<double>& values) {
  std::vector<torch::Tensor> t{torch::tensor(values, torch::kFloat64)};
  AllReduceSum(t);
  const auto a = t[0].accessor<double, 1>();
  std::vector<double> sum(values.size());
  for (size_t k = 0; k < sum.size(); ++k) sum[k] = a[static_cast<int64_t>(k)];
  return sum;
}

void ProcessGroup::BroadcastModule(torch::nn::Module& module, bool buffers_only) {
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> tensors;
  if (!buffers_only) tensors = module.parameters();
  for (const torch::Tensor& b : module.buffers()) tensors.push_back(b);
  impl_->Run("the broadcast of rank 0's weights", [&] {
    for (torch::Tensor& t : tensors) {
      // Gloo broadcasts contiguous tensors in place.
      torch::Tensor c = t.contiguous();
      std::vector<at::Tensor> one{c};
      impl_->group->broadcast(one)->wait();
      if (!c.is_same(t)) t.copy_(c);
    }
  });
}

void ProcessGroup::Barrier() {
  impl_->Run("the end-of-run barrier", [&] { impl_->group->barrier()->wait(); });
}

double ProcessGroup::Max(double value) {
  torch::Tensor t = torch::tensor({value}, torch::kFloat64);
  impl_->Run("an all-reduce", [&] {
    std::vector<at::Tensor> one{t};
    c10d::AllreduceOptions o;
    o.reduceOp = c10d::ReduceOp::MAX;
    impl_->group->allreduce(one, o)->wait();
  });
  return t.item<double>();
}

}  // namespace pairdepth
