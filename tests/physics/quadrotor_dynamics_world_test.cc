// QuadrotorDynamicsWorld (physics/src/quadrotor_dynamics_world.h) against
// Bullet's own btDiscreteDynamicsWorld: the same boxes, the same forces and
// torques at every step, and after every step the same transforms and
// velocities, bit for bit. Covers a fall onto the ground (contacts), two
// boxes colliding, a damped body (applyDamping must still run) and a body
// with continuous collision detection (Bullet's own prediction must run).
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "quadrotor_dynamics_world.h"

namespace servobench::physics {
namespace {

struct BodyOptions {
  double damping = 0.0;
  double ccd_threshold = 0.0;
};

// One Bullet world (stock or QuadrotorDynamicsWorld) with a ground plane and boxes.
template <class WorldT>
struct Scene {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  WorldT world{&dispatcher, &broadphase, &solver, &config};
  btStaticPlaneShape ground_shape{btVector3(0, 0, 1), 0.0};
  btRigidBody ground{btRigidBody::btRigidBodyConstructionInfo(0.0, nullptr, &ground_shape)};
  btBoxShape box{btVector3(0.2, 0.2, 0.05)};
  std::vector<std::unique_ptr<btRigidBody>> bodies;

  explicit Scene(const std::vector<btVector3>& starts, BodyOptions options) {
    world.setGravity(btVector3(0, 0, -9.81));
    world.addRigidBody(&ground);
    for (const btVector3& p : starts) {
      btRigidBody::btRigidBodyConstructionInfo info(1.5, nullptr, &box, btVector3(0.03, 0.03, 0.05));
      info.m_linearDamping = options.damping;
      info.m_angularDamping = options.damping;
      info.m_linearSleepingThreshold = 0.0;
      info.m_angularSleepingThreshold = 0.0;
      info.m_startWorldTransform = btTransform(btQuaternion(0.1, -0.2, 0.3).normalized(), p);
      bodies.push_back(std::make_unique<btRigidBody>(info));
      bodies.back()->setCcdMotionThreshold(options.ccd_threshold);
      // Larger than the box: the sweep meets the ground before the box does.
      bodies.back()->setCcdSweptSphereRadius(0.2);
      world.addRigidBody(bodies.back().get());
    }
  }
  ~Scene() {
    for (auto& b : bodies) world.removeRigidBody(b.get());
    world.removeRigidBody(&ground);
  }

  void Step(int k) {
    for (std::size_t i = 0; i < bodies.size(); ++i) {
      const double s = 0.001 * k + static_cast<double>(i);
      bodies[i]->applyForce(btVector3(std::sin(s) * 3.0, std::cos(2 * s) * 2.0, 9.0 + 4.0 * std::sin(3 * s)),
                            btVector3(0.1, -0.05, 0.02));
      bodies[i]->applyTorque(btVector3(0.01 * std::cos(s), -0.02 * std::sin(s), 0.005));
    }
    world.stepSimulation(0.001, 0, 0.001);
  }
};

bool SameBits(const btVector3& a, const btVector3& b) {
  return std::memcmp(&a.x(), &b.x(), sizeof(double)) == 0 && std::memcmp(&a.y(), &b.y(), sizeof(double)) == 0 &&
         std::memcmp(&a.z(), &b.z(), sizeof(double)) == 0;
}

// Steps both worlds and compares every body after every step; returns how
// many steps ended with at least one touching contact (so a test can check
// that contacts did occur).
int ExpectSameTrajectories(const std::vector<btVector3>& starts, BodyOptions options, int steps) {
  Scene<btDiscreteDynamicsWorld> stock(starts, options);
  Scene<QuadrotorDynamicsWorld> quad(starts, options);
  int steps_with_contact = 0;
  for (int k = 0; k < steps; ++k) {
    stock.Step(k);
    quad.Step(k);
    for (std::size_t i = 0; i < starts.size(); ++i) {
      const btRigidBody& a = *stock.bodies[i];
      const btRigidBody& b = *quad.bodies[i];
      const btTransform& ta = a.getWorldTransform();
      const btTransform& tb = b.getWorldTransform();
      const bool same = SameBits(ta.getOrigin(), tb.getOrigin()) && SameBits(ta.getBasis()[0], tb.getBasis()[0]) &&
                        SameBits(ta.getBasis()[1], tb.getBasis()[1]) && SameBits(ta.getBasis()[2], tb.getBasis()[2]) &&
                        SameBits(a.getLinearVelocity(), b.getLinearVelocity()) &&
                        SameBits(a.getAngularVelocity(), b.getAngularVelocity());
      if (!same) {
        ADD_FAILURE() << "body " << i << " differs after step " << k;
        return steps_with_contact;
      }
    }
    // Predictive (CCD) contacts live in the dispatcher's manifolds too.
    if (stock.dispatcher.getNumManifolds() != quad.dispatcher.getNumManifolds()) {
      ADD_FAILURE() << "manifold count differs after step " << k << ": " << stock.dispatcher.getNumManifolds()
                    << " vs " << quad.dispatcher.getNumManifolds();
      return steps_with_contact;
    }
    bool touching = false;
    for (int m = 0; m < quad.dispatcher.getNumManifolds(); ++m) {
      touching = touching || quad.dispatcher.getManifoldByIndexInternal(m)->getNumContacts() > 0;
    }
    steps_with_contact += touching ? 1 : 0;
  }
  return steps_with_contact;
}

TEST(QuadrotorDynamicsWorldTest, FallOntoTheGroundIsBitIdenticalToBullet) {
  // Thrust below the weight: the box sinks from 0.5 m, lands, and rests on the plane.
  const int contacts = ExpectSameTrajectories({btVector3(0, 0, 0.5)}, {}, 3000);
  EXPECT_GT(contacts, 100);
}

TEST(QuadrotorDynamicsWorldTest, TwoBoxesCollidingAreBitIdenticalToBullet) {
  const int contacts = ExpectSameTrajectories({btVector3(0, 0, 0.3), btVector3(0.3, 0.1, 0.35)}, {}, 2000);
  EXPECT_GT(contacts, 100);
}

TEST(QuadrotorDynamicsWorldTest, DampedBodyIsStillDamped) {
  ExpectSameTrajectories({btVector3(0, 0, 2.0)}, BodyOptions{.damping = 0.3}, 1500);
}

TEST(QuadrotorDynamicsWorldTest, BodyWithContinuousCollisionDetectionGetsBulletsPrediction) {
  const int contacts = ExpectSameTrajectories({btVector3(0, 0, 1.0)}, BodyOptions{.ccd_threshold = 1e-4}, 2000);
  EXPECT_GT(contacts, 50);  // 92 steps on Bullet 3.24
}

}  // namespace
}  // namespace servobench::physics
