fracrecon_module(core
  SOURCES result.cc image_geometry.cc mesh.cc mesh_primitives.cc rigid_transform.cc progress.cc
    fragment_motion.cc edge_level.cc
  DEPS Eigen3::Eigen spdlog::spdlog)
