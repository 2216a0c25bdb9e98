# Single-frame and streaming inference. Only denoiser.cc and temporal_denoiser.cc include LibTorch.
pairdepth_add_library(NAME infer SRCS denoiser.cc temporal_denoiser.cc denoise_recording.cc
  DEPS pairdepth_dataset pairdepth_filters pairdepth_io pairdepth_util opencv_core opencv_imgproc)
# LibTorch private to infer/, as to train/: its headers take OpenCV images and paths.
target_link_libraries(pairdepth_infer PRIVATE pairdepth_nn torch)

pairdepth_add_test(FOLDER infer NAME denoiser_test SRCS denoiser_test.cc
  DEPS pairdepth_infer pairdepth_nn pairdepth_sim)
pairdepth_add_test(FOLDER infer NAME temporal_denoiser_test SRCS temporal_denoiser_test.cc
  DEPS pairdepth_infer pairdepth_nn pairdepth_sim)
