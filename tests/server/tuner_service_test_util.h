// Helpers shared by the server tests: test folders and files (named here from
// sltune/testing), waiting for a condition without timing anything, raw calls
// to the health and reflection services (their generated stubs are not
// installed by Debian, so requests are encoded by hand and answers read with
// protobuf's UnknownFieldSet), a self-signed certificate made with the openssl
// CLI, and the real daemon in this process (InProcessDaemonTest).
#pragma once

#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <pthread.h>

#include <condition_variable>
#include <map>
#include <atomic>
#include <mutex>
#include <stdexcept>

#include <google/protobuf/unknown_field_set.h>
#include <gtest/gtest.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>

#include "event_queue.h"
#include "sltune/server/session_manager.h"
#include "sltune/testing/files.h"
#include "sltune/testing/temp_dir.h"
#include "tuner_server.h"
#include "sltune/v1/tuner.grpc.pb.h"

namespace sltune::server::testing {

using sltune::testing::ReadText;
using sltune::testing::TempDir;
using sltune::testing::WriteText;

// Polls `condition` until it holds. The limit only keeps a broken build from
// hanging CI; no test depends on how fast anything is.
inline bool Eventually(const std::function<bool()>& condition,
                       std::chrono::seconds limit = std::chrono::seconds(120)) {
  const auto give_up = std::chrono::steady_clock::now() + limit;
  while (!condition()) {
    if (std::chrono::steady_clock::now() > give_up) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}


inline std::string CurrentThreadName() {
  char name[32] = {};
  pthread_getname_np(pthread_self(), name, sizeof(name));
  return name;
}

// ---- a session manager for service-level tests -----------------------------------------

// Answers from memory, records what it was asked and on which thread, and
// hands its watch queues to the test, which pushes events into them. Sessions
// are "s-fake-N"; the state machine is a small part of the real one. It is
// its own rig operations too (Evaluate, Decode, CheckRig, Calibrate, Scan).
class FakeSessionManager final : public SessionManager, public RigOperations {
 public:
  RigOperations& rig_operations() override { return *this; }
  void Shutdown() override {
    std::lock_guard lock(mutex_);
    for (auto& queue : queues_) queue->Finish();
  }

  std::vector<v1::RigInfo> ListRigs() override {
    if (throw_in_list_rigs) throw std::runtime_error("boom");
    v1::RigInfo rig;
    rig.set_spec("sim:board");
    rig.set_is_virtual(true);
    return {rig};
  }
  core::StatusOr<v1::RigInfo> GetRig(const std::string& spec) override {
    Note("GetRig");
    if (spec != "sim:board") return core::NotFound("rig '" + spec + "' is unknown");
    return ListRigs().front();
  }
  core::StatusOr<v1::RigCheckReport> CheckRig(const v1::CheckRigRequest& request) override {
    Note("CheckRig");
    if (request.spec() != "sim:board") return core::NotFound("rig '" + request.spec() + "' is unknown");
    v1::RigCheckReport report;
    *report.mutable_rig() = ListRigs().front();
    return report;
  }
  // Set-up calls: the real ones are tested through the daemon (tests/clients/rig_setup_e2e_test.cc).
  core::Status ShowOnRig(const v1::ShowOnRigRequest& /*request*/, const ShowSink& /*emit*/,
                         const std::function<bool(double)>& /*wait_for_stop*/) override {
    Note("ShowOnRig");
    return core::FailedPrecondition("the fake manager shows nothing");
  }
  core::StatusOr<v1::PreviewRigResponse> PreviewRig(const v1::PreviewRigRequest& /*request*/) override {
    Note("PreviewRig");
    return core::FailedPrecondition("the fake manager has no camera");
  }
  core::StatusOr<v1::RigExposureResponse> RigExposure(const v1::RigExposureRequest& /*request*/) override {
    Note("RigExposure");
    return core::FailedPrecondition("the fake manager has no camera");
  }

  core::StatusOr<v1::Session> Create(const v1::CreateSessionRequest& request) override {
    Note("Create");
    std::lock_guard lock(mutex_);
    v1::Session session;
    session.set_id("s-fake-" + std::to_string(sessions_.size() + 1));
    session.set_name(request.name());
    session.set_rig(request.rig());
    session.set_state(v1::SESSION_STATE_CREATED);
    sessions_[session.id()] = session;
    return session;
  }
  core::StatusOr<v1::EstimateCostResponse> EstimateCost(const v1::EstimateCostRequest& /*request*/) override {
    Note("EstimateCost");
    return core::FailedPrecondition("the fake manager estimates no cost");
  }
  core::StatusOr<v1::Session> Start(const std::string& id) override { return Move(id, "Start", v1::SESSION_STATE_CREATED, v1::SESSION_STATE_RUNNING); }
  core::StatusOr<v1::Session> Pause(const std::string& id) override { return Move(id, "Pause", v1::SESSION_STATE_RUNNING, v1::SESSION_STATE_PAUSED); }
  core::StatusOr<v1::Session> Resume(const std::string& id) override { return Move(id, "Resume", v1::SESSION_STATE_PAUSED, v1::SESSION_STATE_RUNNING); }
  core::StatusOr<v1::Session> Stop(const std::string& id) override { return Move(id, "Stop", v1::SESSION_STATE_RUNNING, v1::SESSION_STATE_STOPPED); }
  core::StatusOr<v1::Session> Get(const std::string& id) override {
    Note("Get");
    std::lock_guard lock(mutex_);
    auto found = sessions_.find(id);
    if (found == sessions_.end()) return core::NotFound("session '" + id + "' not found");
    return found->second;
  }
  std::vector<v1::Session> List(const v1::ListSessionsRequest& /*request*/) override {
    Note("List");
    std::lock_guard lock(mutex_);
    std::vector<v1::Session> out;
    for (const auto& [id, session] : sessions_) out.push_back(session);
    return out;
  }
  core::Status Delete(const std::string& id) override {
    Note("Delete");
    std::lock_guard lock(mutex_);
    if (sessions_.erase(id) == 0) return core::NotFound("session '" + id + "' not found");
    return core::Status::Ok();
  }

  core::StatusOr<std::shared_ptr<WatcherQueue>> Watch(const v1::WatchSessionRequest& request) override {
    Note("Watch");
    std::lock_guard lock(mutex_);
    last_watch_request_ = request;
    if (sessions_.count(request.session_id()) == 0) {
      return core::NotFound("session '" + request.session_id() + "' not found");
    }
    auto queue = std::make_shared<WatcherQueue>(request.max_queue());
    queues_.push_back(queue);
    watch_ready_.notify_all();
    return queue;
  }

  core::StatusOr<v1::PatternSet> GetPatterns(const v1::GetResultRequest& request) override {
    Note("GetPatterns");
    if (!Get(request.session_id()).ok()) return core::NotFound("session '" + request.session_id() + "' not found");
    return v1::PatternSet();
  }
  core::StatusOr<v1::DecoderWeights> GetDecoder(const v1::GetResultRequest& request) override {
    Note("GetDecoder");
    if (!Get(request.session_id()).ok()) return core::NotFound("session '" + request.session_id() + "' not found");
    return v1::DecoderWeights();
  }
  core::StatusOr<v1::ListCheckpointsResponse> ListCheckpoints(const std::string& id) override {
    Note("ListCheckpoints");
    if (!Get(id).ok()) return core::NotFound("session '" + id + "' not found");
    return v1::ListCheckpointsResponse();
  }
  core::StatusOr<v1::EvaluateResponse> Evaluate(const v1::EvaluateRequest& /*request*/) override {
    Note("Evaluate");
    std::unique_lock lock(mutex_);
    evaluating_ = true;
    evaluate_changed_.notify_all();
    evaluate_changed_.wait(lock, [this] { return !hold_evaluate_; });
    evaluating_ = false;
    v1::EvaluateResponse response;
    response.set_truth("simulator");
    return response;
  }
  core::StatusOr<v1::DecodeResponse> Decode(const v1::DecodeRequest& /*request*/) override {
    Note("Decode");
    return v1::DecodeResponse();
  }
  // Emits `calibration_events` progress events then a result; with
  // HoldCalibration(true) it then waits until the call is cancelled.
  core::Status Calibrate(const v1::CalibrateRequest& request, const CalibrationSink& emit,
                         const std::function<bool()>& cancelled) override {
    Note("Calibrate");
    if (request.rig() != "sim:board") return core::NotFound("rig '" + request.rig() + "' is unknown");
    for (int i = 0; i < calibration_events_; ++i) {
      v1::CalibrationEvent event;
      event.mutable_progress()->set_pose(i);
      emit(event);
    }
    while (hold_calibration_.load()) {
      if (cancelled()) {
        calibration_saw_cancel_ = true;
        return core::FailedPrecondition("cancelled");
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    v1::CalibrationEvent result;
    result.mutable_result()->set_poses_used(calibration_events_);
    emit(result);
    return core::Status::Ok();
  }
  core::StatusOr<v1::ScanResponse> Scan(const v1::ScanRequest& /*request*/) override {
    Note("Scan");
    return v1::ScanResponse();
  }
  int calibration_events_ = 3;
  std::atomic<bool> hold_calibration_{false};
  std::atomic<bool> calibration_saw_cancel_{false};

  // ---- for the test

  // Evaluate waits until released: shows it does not occupy a gRPC thread.
  void HoldEvaluate(bool hold) {
    std::lock_guard lock(mutex_);
    hold_evaluate_ = hold;
    evaluate_changed_.notify_all();
  }
  bool WaitUntilEvaluating() {
    std::unique_lock lock(mutex_);
    return evaluate_changed_.wait_for(lock, std::chrono::seconds(120), [this] { return evaluating_; });
  }
  // The n-th queue handed out by Watch (waits for it).
  std::shared_ptr<WatcherQueue> WatchQueue(std::size_t n) {
    std::unique_lock lock(mutex_);
    watch_ready_.wait_for(lock, std::chrono::seconds(120), [&] { return queues_.size() > n; });
    return queues_.size() > n ? queues_[n] : nullptr;
  }
  v1::WatchSessionRequest last_watch_request() {
    std::lock_guard lock(mutex_);
    return last_watch_request_;
  }
  // The name of the thread the call `method` last ran on ("" = never called).
  std::string ThreadOf(const std::string& method) {
    std::lock_guard lock(mutex_);
    auto found = threads_.find(method);
    return found == threads_.end() ? std::string() : found->second;
  }
  int Calls() {
    std::lock_guard lock(mutex_);
    return calls_;
  }

  bool throw_in_list_rigs = false;

 private:
  void Note(const std::string& method) {
    std::lock_guard lock(mutex_);
    threads_[method] = CurrentThreadName();
    ++calls_;
  }
  core::StatusOr<v1::Session> Move(const std::string& id, const char* method, v1::SessionState from,
                                   v1::SessionState to) {
    Note(method);
    std::lock_guard lock(mutex_);
    auto found = sessions_.find(id);
    if (found == sessions_.end()) return core::NotFound("session '" + id + "' not found");
    if (found->second.state() != from) {
      return core::FailedPrecondition(std::string(method) + ": session " + id + " is in the wrong state");
    }
    found->second.set_state(to);
    return found->second;
  }

  std::mutex mutex_;
  std::condition_variable watch_ready_;
  std::condition_variable evaluate_changed_;
  std::map<std::string, v1::Session> sessions_;
  std::vector<std::shared_ptr<WatcherQueue>> queues_;
  v1::WatchSessionRequest last_watch_request_;
  std::map<std::string, std::string> threads_;
  int calls_ = 0;
  bool hold_evaluate_ = false;
  bool evaluating_ = false;
};

// ---- raw protobuf wire format --------------------------------------------------------

inline std::string LengthDelimited(int field, const std::string& bytes) {
  std::string out(1, static_cast<char>((field << 3) | 2));
  std::size_t length = bytes.size();
  do {
    unsigned char byte = length & 0x7f;
    length >>= 7;
    if (length != 0) byte |= 0x80;
    out += static_cast<char>(byte);
  } while (length != 0);
  return out + bytes;
}

inline grpc::ByteBuffer ToByteBuffer(const std::string& bytes) {
  grpc::Slice slice(bytes.data(), bytes.size());
  return grpc::ByteBuffer(&slice, 1);
}

inline std::string FromByteBuffer(const grpc::ByteBuffer& buffer) {
  std::vector<grpc::Slice> slices;
  std::string out;
  if (!buffer.Dump(&slices).ok()) return out;
  for (const auto& slice : slices) out.append(reinterpret_cast<const char*>(slice.begin()), slice.size());
  return out;
}

struct RawReply {
  grpc::Status status;
  std::string bytes;
};

// One unary call by method name with serialized request bytes.
inline RawReply RawUnaryCall(const std::shared_ptr<grpc::Channel>& channel, const std::string& method,
                             const std::string& request) {
  grpc::GenericStub stub(channel);
  grpc::CompletionQueue queue;
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  const grpc::ByteBuffer request_buffer = ToByteBuffer(request);
  auto call = stub.PrepareUnaryCall(&context, method, request_buffer, &queue);
  call->StartCall();
  grpc::ByteBuffer response;
  RawReply reply;
  call->Finish(&response, &reply.status, reinterpret_cast<void*>(1));
  void* tag = nullptr;
  bool ok = false;
  queue.Next(&tag, &ok);
  reply.bytes = FromByteBuffer(response);
  queue.Shutdown();
  while (queue.Next(&tag, &ok)) {
  }
  return reply;
}

// grpc.health.v1.Health/Check for `service` ("" = the server): the
// ServingStatus number (1 = SERVING, 2 = NOT_SERVING), or -1 on failure.
inline int HealthStatus(const std::shared_ptr<grpc::Channel>& channel, const std::string& service) {
  const RawReply reply = RawUnaryCall(channel, "/grpc.health.v1.Health/Check",
                                      service.empty() ? std::string() : LengthDelimited(1, service));
  if (!reply.status.ok()) return -1;
  google::protobuf::UnknownFieldSet fields;
  if (!fields.ParseFromString(reply.bytes)) return -1;
  for (int i = 0; i < fields.field_count(); ++i) {
    if (fields.field(i).number() == 1 && fields.field(i).type() == google::protobuf::UnknownField::TYPE_VARINT) {
      return static_cast<int>(fields.field(i).varint());
    }
  }
  return 0;  // proto3 default: UNKNOWN
}

// The services listed by grpc.reflection.v1alpha.ServerReflection (list_services).
inline std::vector<std::string> ReflectionServices(const std::shared_ptr<grpc::Channel>& channel) {
  grpc::GenericStub stub(channel);
  grpc::CompletionQueue queue;
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  void* tag = nullptr;
  bool ok = false;
  auto step = [&](auto&& start) {
    start(reinterpret_cast<void*>(1));
    return queue.Next(&tag, &ok) && ok;
  };
  std::vector<std::string> names;
  auto call = stub.PrepareCall(&context, "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo", &queue);
  // ServerReflectionRequest { string list_services = 7; }
  const grpc::ByteBuffer request = ToByteBuffer(LengthDelimited(7, ""));
  grpc::ByteBuffer response;
  grpc::Status status;
  const bool exchanged = step([&](void* t) { call->StartCall(t); }) && step([&](void* t) { call->Write(request, t); }) &&
                         step([&](void* t) { call->WritesDone(t); }) && step([&](void* t) { call->Read(&response, t); });
  step([&](void* t) { call->Finish(&status, t); });
  queue.Shutdown();
  while (queue.Next(&tag, &ok)) {
  }
  if (!exchanged) return names;
  // ServerReflectionResponse { ListServiceResponse list_services_response = 6; }
  // ListServiceResponse { repeated ServiceResponse service = 1; }, ServiceResponse { string name = 1; }
  google::protobuf::UnknownFieldSet reply;
  if (!reply.ParseFromString(FromByteBuffer(response))) return names;
  for (int i = 0; i < reply.field_count(); ++i) {
    if (reply.field(i).number() != 6) continue;
    google::protobuf::UnknownFieldSet list;
    list.ParseFromString(reply.field(i).length_delimited());
    for (int j = 0; j < list.field_count(); ++j) {
      google::protobuf::UnknownFieldSet service;
      service.ParseFromString(list.field(j).length_delimited());
      for (int k = 0; k < service.field_count(); ++k) {
        if (service.field(k).number() == 1) names.push_back(service.field(k).length_delimited());
      }
    }
  }
  return names;
}

// ---- TLS --------------------------------------------------------------------------

inline bool HaveOpenssl() { return std::system("openssl version > /dev/null 2>&1") == 0; }

// A self-signed EC certificate for localhost and 127.0.0.1 in `dir`
// (cert.pem, key.pem); false when openssl fails.
inline bool MakeSelfSignedCert(const std::filesystem::path& dir, const std::string& stem = "") {
  const std::string command = "openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 2 "
                              "-subj /CN=localhost -addext subjectAltName=DNS:localhost,IP:127.0.0.1 -keyout '" +
                              (dir / (stem + "key.pem")).string() + "' -out '" + (dir / (stem + "cert.pem")).string() +
                              "' > /dev/null 2>&1";
  return std::system(command.c_str()) == 0;
}

}  // namespace sltune::server::testing

namespace sltune::server {

// The real session manager and Tuner server in this process, the server on a
// unix socket in `dir` (options.state_dir is the caller's). gtest ASSERTs:
// check HasFatalFailure() after.
// Scene files under the test folders' root may be named unless `given` says otherwise.
inline void StartRealDaemon(const std::filesystem::path& dir, const DaemonOptions& given,
                            std::unique_ptr<SessionManager>* manager, std::unique_ptr<TunerServer>* server) {
  DaemonOptions options = given;
  if (options.scene_dirs.empty()) options.scene_dirs = {sltune::testing::TempRoot()};
  auto opened = SessionManager::Open(options);
  ASSERT_TRUE(opened.ok()) << opened.status().ToString();
  *manager = std::move(*opened);
  ServerOptions server_options;
  server_options.unix_socket = (dir / "sltuned.sock").string();
  auto started = TunerServer::Start(**manager, server_options);
  ASSERT_TRUE(started.ok()) << started.status().ToString();
  *server = std::move(*started);
}

// Shuts both down in sltuned's order (the server stops taking calls, the
// sessions stop, open calls get 30 s) and destroys them.
inline void StopRealDaemon(std::unique_ptr<SessionManager>& manager, std::unique_ptr<TunerServer>& server) {
  if (server) server->BeginShutdown();
  if (manager) manager->Shutdown();
  if (server) server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(30));
  server.reset();
  manager.reset();
}

// The base of the tests of the Tuner service on a FakeSessionManager: the
// server on a unix socket in dir_ and a stub to it, all owned by the fixture.
class FakeManagerServiceTest : public ::testing::Test {
 protected:
  // What SetUp starts the server with; a test fixture may add to it (a
  // service hook). A hook that uses the derived fixture's members must stop
  // the server in its TearDown (server_.reset()), before they go.
  virtual ServerOptions Options() {
    ServerOptions options;
    options.unix_socket = (dir_.path() / "sltuned.sock").string();
    return options;
  }

  void SetUp() override {
    auto server = TunerServer::Start(manager_, Options());
    ASSERT_TRUE(server.ok()) << server.status().ToString();
    server_ = std::move(*server);
    channel_ = grpc::CreateChannel(server_->addresses().front(), grpc::InsecureChannelCredentials());
    stub_ = v1::Tuner::NewStub(channel_);
  }

  // A session on the fake manager, through the service.
  std::string CreateFakeSession() {
    v1::CreateSessionRequest request;
    request.set_rig("sim:board");
    v1::Session session;
    grpc::ClientContext context;
    EXPECT_TRUE(stub_->CreateSession(&context, request, &session).ok());
    return session.id();
  }

  testing::TempDir dir_;
  testing::FakeSessionManager manager_;
  std::unique_ptr<TunerServer> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Tuner::Stub> stub_;
};

// The base of the tests that call the real session manager and Tuner server in
// this process (StartRealDaemon) through a stub on its unix socket. The fixture
// owns all of it: dir_ (socket and, unless the options say otherwise, state)
// outlives the daemon, which TearDown stops.
class InProcessDaemonTest : public ::testing::Test {
 protected:
  // options.state_dir, when empty, is dir_/state. gtest ASSERTs: check
  // HasFatalFailure() after.
  void StartDaemon(DaemonOptions options = {}) {
    if (options.state_dir.empty()) options.state_dir = dir_.path() / "state";
    StartRealDaemon(dir_.path(), options, &manager_, &server_);
    if (::testing::Test::HasFatalFailure()) return;
    channel_ = grpc::CreateChannel(server_->addresses().front(), grpc::InsecureChannelCredentials());
    stub_ = v1::Tuner::NewStub(channel_);
  }
  // In sltuned's order (StopRealDaemon); StartDaemon may follow, on the same state.
  void StopDaemon() {
    stub_.reset();
    channel_.reset();
    StopRealDaemon(manager_, server_);
  }
  void TearDown() override { StopDaemon(); }

  testing::TempDir dir_;
  std::unique_ptr<SessionManager> manager_;
  std::unique_ptr<TunerServer> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Tuner::Stub> stub_;
};

// One unary call with a deadline that only stops a broken build from hanging.
template <typename Request, typename Response, typename Method>
grpc::Status Call(v1::Tuner::Stub& stub, Method method, const Request& request, Response* response) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(300));
  return (stub.*method)(&context, request, response);
}

}  // namespace sltune::server
