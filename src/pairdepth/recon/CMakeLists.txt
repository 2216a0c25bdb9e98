# 3D reconstruction from (raw, filtered or denoised) depth: TSDF fusion, mesh distances and
# mesh renderings. The only library that links Open3D (Debian's libopen3d-dev 0.16; its
# headers are SYSTEM includes through the imported target, so -Werror does not apply).
pairdepth_add_library(NAME recon SRCS mesh_io.cc
  DEPS pairdepth_io pairdepth_geometry pairdepth_util opencv_core)
target_link_libraries(pairdepth_recon PRIVATE Open3D::Open3D)

pairdepth_add_test(FOLDER recon NAME mesh_io_test SRCS mesh_io_test.cc DEPS pairdepth_recon)

# Mesh distances (RaycastingScene::ComputeDistance) and the software mesh renderer.
target_sources(pairdepth_recon PRIVATE mesh_distance.cc render.cc)
target_link_libraries(pairdepth_recon PUBLIC opencv_imgproc)
pairdepth_add_test(FOLDER recon NAME mesh_distance_test SRCS mesh_distance_test.cc DEPS pairdepth_recon)
pairdepth_add_test(FOLDER recon NAME render_test SRCS render_test.cc DEPS pairdepth_recon)
# Camera trajectories (TUM, Open3D .log) and TSDF fusion (pairdepth fuse).
target_sources(pairdepth_recon PRIVATE poses.cc fusion.cc)
# OpenMP: only to size Open3D's OpenMP loops by --threads (omp_set_num_threads).
find_package(OpenMP REQUIRED COMPONENTS CXX)
target_link_libraries(pairdepth_recon PRIVATE opencv_imgproc OpenMP::OpenMP_CXX)
pairdepth_add_test(FOLDER recon NAME poses_test SRCS poses_test.cc DEPS pairdepth_recon)
pairdepth_add_test(FOLDER recon NAME fusion_test SRCS fusion_test.cc DEPS pairdepth_recon pairdepth_sim)
