// The c10d process group: ProcessGroupGloo over a TCPStore, with every collective's failure
// turned into an InputError. Only this file includes c10d's headers (and needs
// -DUSE_C10D_GLOO, libgloo-dev).

#include "pairdepth/train/process_group.h"

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdlib>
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

void ProcessGroup::AllReduceGradients(torch::nn::Module& module, size_t bucket_bytes) {
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> params = module.parameters();
  // Buckets of consecutive parameters, flattened; every rank builds the same ones.
  std::vector<std::vector<size_t>> buckets(1);
  size_t bytes = 0;
  for (size_t i = 0; i < params.size(); ++i) {
    const size_t b = static_cast<size_t>(params[i].numel()) * sizeof(float);
    if (!buckets.back().empty() && bytes + b > bucket_bytes) {
      buckets.emplace_back();
      bytes = 0;
    }
    buckets.back().push_back(i);
    bytes += b;
  }
  std::vector<torch::Tensor> flat;
  for (const std::vector<size_t>& bucket : buckets) {
    std::vector<torch::Tensor> parts;
    for (size_t i : bucket) {
      const torch::Tensor& g = params[i].grad();
      parts.push_back(g.defined() ? g.reshape({-1}) : torch::zeros({params[i].numel()}));
    }
    flat.push_back(torch::cat(parts));
  }
  impl_->Run("the gradients' all-reduce", [&] {
    std::vector<c10::intrusive_ptr<c10d::Work>> works;
    for (torch::Tensor& f : flat) {
      std::vector<at::Tensor> one{f};
      works.push_back(impl_->group->allreduce(one));
    }
    for (auto& w : works) w->wait();
  });
  for (size_t k = 0; k < buckets.size(); ++k) {
    int64_t offset = 0;
    for (size_t i : buckets[k]) {
      torch::Tensor& p = params[i];
      const int64_t n = p.numel();
      torch::Tensor g = flat[k].slice(0, offset, offset + n).view(p.sizes());
      if (p.grad().defined()) {
        p.mutable_grad().copy_(g);
      } else {
        p.mutable_grad() = g.clone();
      }
      offset += n;
    }
  }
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
