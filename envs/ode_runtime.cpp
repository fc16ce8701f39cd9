#include "envs/ode_runtime.h"

#include <ode/ode.h>

#include <mutex>

#include "core/check.h"

namespace tailsafe::envs {
namespace {
std::mutex& LibraryMutex() {
  static std::mutex m;
  return m;
}
int& LibraryUsers() {
  static int users = 0;
  return users;
}
}  // namespace

OdeLibrary::OdeLibrary() {
  std::lock_guard<std::mutex> lock(LibraryMutex());
  if (LibraryUsers()++ == 0) {
    TS_CHECK(dInitODE2(0) != 0) << "dInitODE2 failed";
  }
}

OdeLibrary::~OdeLibrary() {
  std::lock_guard<std::mutex> lock(LibraryMutex());
  if (--LibraryUsers() == 0) dCloseODE();
}

void OdeLibrary::PrepareThread() { dAllocateODEDataForThread(dAllocateMaskAll); }
void OdeLibrary::ReleaseThread() { dCleanupODEAllDataForThread(); }

OdeWorld::OdeWorld(bool with_collision) {
  world_ = dWorldCreate();
  // ODE's default step threading is one process-wide "fake sync" instance that is not safe when
  // worlds are stepped from several threads at once: give each world its own (self-threaded).
  threading_ = dThreadingAllocateSelfThreadedImplementation();
  dWorldSetStepThreadingImplementation(world_, dThreadingImplementationGetFunctions(threading_),
                                       threading_);
  if (with_collision) {
    space_ = dSimpleSpaceCreate(nullptr);
    contacts_ = dJointGroupCreate(0);
  }
}

OdeWorld::~OdeWorld() {
  if (contacts_) dJointGroupDestroy(contacts_);
  if (space_) dSpaceDestroy(space_);
  dWorldSetStepThreadingImplementation(world_, nullptr, nullptr);
  dWorldDestroy(world_);
  dThreadingFreeImplementation(threading_);
}

}  // namespace tailsafe::envs
