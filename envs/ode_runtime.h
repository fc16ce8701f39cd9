// ODE's process-wide initialisation and a world, as RAII objects.
//
// OdeLibrary reference-counts dInitODE2 / dCloseODE, so every env holds one and the library is
// initialised exactly while some env exists. OdeWorld owns a world (and optionally a collision
// space and contact group). Heavy ODE headers stay in .cpp files: the handles are opaque here.
#ifndef TAILSAFE_ENVS_ODE_RUNTIME_H_
#define TAILSAFE_ENVS_ODE_RUNTIME_H_

struct dxWorld;
struct dxSpace;
struct dxJointGroup;
struct dxThreadingImplementation;

namespace tailsafe::envs {

class OdeLibrary {
 public:
  OdeLibrary();
  ~OdeLibrary();
  OdeLibrary(const OdeLibrary&) = delete;
  OdeLibrary& operator=(const OdeLibrary&) = delete;
  // Prepares the calling thread for ODE (needed once per worker thread that steps worlds).
  static void PrepareThread();
  // Frees what PrepareThread allocated (before the thread exits).
  static void ReleaseThread();
};

class OdeWorld {
 public:
  explicit OdeWorld(bool with_collision);
  ~OdeWorld();
  OdeWorld(const OdeWorld&) = delete;
  OdeWorld& operator=(const OdeWorld&) = delete;

  dxWorld* world() const { return world_; }
  dxSpace* space() const { return space_; }
  dxJointGroup* contacts() const { return contacts_; }

 private:
  OdeLibrary library_;
  dxWorld* world_ = nullptr;
  dxSpace* space_ = nullptr;
  dxJointGroup* contacts_ = nullptr;
  dxThreadingImplementation* threading_ = nullptr;
};

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_ODE_RUNTIME_H_
