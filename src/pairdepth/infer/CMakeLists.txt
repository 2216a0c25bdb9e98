# Single-frame and streaming inference. Only denoiser.cc and temporal_denoiser.cc include LibTorch.
pairdepth_add_library(NAME infer SRCS denoiser.cc temporal_denoiser.cc denoise_recording.cc
  DEPS pairdepth_nn pairdepth_dataset pairdepth_filters pairdepth_io pairdepth_util torch opencv_core
       opencv_imgproc)

pairdepth_add_test(FOLDER infer NAME denoiser_test SRCS denoiser_test.cc
  DEPS pairdepth_infer pairdepth_sim)
pairdepth_add_test(FOLDER infer NAME temporal_denoiser_test SRCS temporal_denoiser_test.cc
  DEPS pairdepth_infer pairdepth_sim)
