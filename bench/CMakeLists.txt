# Google Benchmark programs, one per hot path. They print their own figures; nothing here
# runs in ctest. Run e.g. ./build/bin/bench_geometry --benchmark_min_time=0.5
function(pairdepth_add_bench NAME)
  cmake_parse_arguments(ARG "" "" "SRCS;DEPS" ${ARGN})
  add_executable(${NAME} ${ARG_SRCS})
  target_link_libraries(${NAME} PRIVATE ${ARG_DEPS} benchmark::benchmark pairdepth_warnings)
endfunction()

pairdepth_add_bench(bench_geometry SRCS bench_geometry.cc DEPS pairdepth_geometry)
pairdepth_add_bench(bench_io SRCS bench_io.cc DEPS pairdepth_io)
pairdepth_add_bench(bench_sim SRCS bench_sim.cc DEPS pairdepth_sim)
pairdepth_add_bench(bench_warp SRCS bench_warp.cc DEPS pairdepth_warp)

# Evaluation programs (plain executables printing tables, not Google Benchmark).
add_executable(eval_align eval_align.cc)
target_link_libraries(eval_align PRIVATE pairdepth_align pairdepth_sim CLI11::CLI11 pairdepth_warnings)
add_executable(eval_dataset eval_dataset.cc)
target_link_libraries(eval_dataset PRIVATE pairdepth_dataset pairdepth_align pairdepth_sim CLI11::CLI11 pairdepth_warnings)

pairdepth_add_bench(bench_filters SRCS bench_filters.cc DEPS pairdepth_filters)
add_executable(eval_filters eval_filters.cc)
target_link_libraries(eval_filters PRIVATE pairdepth_filters pairdepth_io CLI11::CLI11 pairdepth_warnings)

# UNet inference speed next to a torch matmul (plain program; links LibTorch via pairdepth_nn).
add_executable(bench_unet bench_unet.cc)
target_link_libraries(bench_unet PRIVATE pairdepth_nn CLI11::CLI11 pairdepth_warnings)
# A trained UNet against raw LQ depth on a dataset's test fold (targets and simulated clean depth).
add_executable(eval_unet eval_unet.cc)
target_link_libraries(eval_unet PRIVATE pairdepth_infer pairdepth_nn pairdepth_dataset pairdepth_metrics pairdepth_sim pairdepth_warp CLI11::CLI11 pairdepth_warnings)

# pairdepth denoise speed: Denoiser ms/frame next to a matmul, DenoiseRecording frames/s.
add_executable(bench_denoise bench_denoise.cc)
target_link_libraries(bench_denoise PRIVATE pairdepth_infer pairdepth_nn pairdepth_sim CLI11::CLI11
                                            pairdepth_warnings)

# Streaming U+L inference (pairdepth denoise --temporal) ms/frame next to single-frame U.
add_executable(bench_temporal bench_temporal.cc)
target_link_libraries(bench_temporal PRIVATE pairdepth_infer pairdepth_nn CLI11::CLI11 pairdepth_warnings)

# Mesh distances both ways (Open3D's RaycastingScene) and the software mesh renderer.
add_executable(bench_mesh_distance bench_mesh_distance.cc)
target_link_libraries(bench_mesh_distance PRIVATE pairdepth_recon CLI11::CLI11 pairdepth_warnings)
# pairdepth fuse speed: FuseFrames on 7 simulated 640x480 frames (static, given, tracked).
add_executable(bench_fusion bench_fusion.cc)
target_link_libraries(bench_fusion PRIVATE pairdepth_recon pairdepth_sim CLI11::CLI11 pairdepth_warnings)

# The paper's reconstruction experiment (section 6) on a simulated chair-turn take.
add_executable(eval_recon eval_recon.cc)
target_link_libraries(eval_recon PRIVATE pairdepth_pipeline pairdepth_filters pairdepth_sim CLI11::CLI11 pairdepth_warnings)

# Exported ONNX models in OpenCV DNN next to LibTorch: ms/frame for U and U+L, sizes FP32/FP16.
add_executable(bench_export bench_export.cc)
target_link_libraries(bench_export PRIVATE pairdepth_deploy pairdepth_infer pairdepth_nn torch CLI11::CLI11 pairdepth_warnings)

# Data-parallel training throughput: 1 process x 2 threads vs 2 ranks x 1 thread on loopback.
add_executable(bench_distributed bench_distributed.cc)
target_link_libraries(bench_distributed PRIVATE pairdepth_train pairdepth_sim pairdepth_dataset CLI11::CLI11 pairdepth_warnings)
