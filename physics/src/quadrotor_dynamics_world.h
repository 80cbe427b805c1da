// Internal to physics/ (world.cc and its test): the Bullet world every cell
// of a World steps. Compile with BT_USE_DOUBLE_PRECISION, as the rest of
// physics/.
#pragma once

#include <btBulletDynamicsCommon.h>

namespace servobench::physics {

// btDiscreteDynamicsWorld with two computations of every step skipped where
// their results are thrown away for servobench's bodies; everything else is
// Bullet's own code, so the trajectories are bit-identical.
//  * predictUnconstraintMotion damps each body's velocities by
//    pow(1 - damping, h) before predicting its transform. servobench's
//    bodies have zero linear and angular damping and no "additional damping"
//    (AddVehicle), so the factor is pow(1, h) == 1 exactly (C11 F.10.4.4)
//    and v * 1 == v: two std::pow calls per body per substep (perf: 2.8 % of
//    paper_sim's loop) that change nothing. A body with damping still gets
//    applyDamping; Bullet has no getter for "additional damping", so a body
//    with zero damping must not use it (btRigidBodyConstructionInfo's
//    m_additionalDamping, false by default and in AddVehicle).
//  * createPredictiveContacts integrates every body's transform once more
//    only to compare the motion with its CCD threshold; with continuous
//    collision detection off for a body (threshold 0, Bullet's default and
//    servobench's) the predicted transform is discarded and only
//    setHitFraction(1) remains (perf: 4.7 % of paper_sim's loop). When any
//    body has a threshold, Bullet's own version runs.
class QuadrotorDynamicsWorld final : public btDiscreteDynamicsWorld {
 public:
  using btDiscreteDynamicsWorld::btDiscreteDynamicsWorld;

 protected:
  void predictUnconstraintMotion(btScalar h) override {
    for (int i = 0; i < m_nonStaticRigidBodies.size(); ++i) {
      btRigidBody* body = m_nonStaticRigidBodies[i];
      if (body->isStaticOrKinematicObject()) continue;
      if (body->getLinearDamping() != 0.0 || body->getAngularDamping() != 0.0) body->applyDamping(h);
      body->predictIntegratedTransform(h, body->getInterpolationWorldTransform());
    }
  }

  void createPredictiveContacts(btScalar h) override {
    for (int i = 0; i < m_nonStaticRigidBodies.size(); ++i) {
      if (m_nonStaticRigidBodies[i]->getCcdSquareMotionThreshold() != 0.0) {
        btDiscreteDynamicsWorld::createPredictiveContacts(h);
        return;
      }
    }
    releasePredictiveContacts();
    for (int i = 0; i < m_nonStaticRigidBodies.size(); ++i) m_nonStaticRigidBodies[i]->setHitFraction(1.0);
  }
};

}  // namespace servobench::physics
