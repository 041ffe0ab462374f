//! URDF arm: loading, k kinematics, rapier3d multibody, twist → joint mapping (issue 4).
