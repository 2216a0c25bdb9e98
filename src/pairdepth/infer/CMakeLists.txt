# Single-frame inference with a trained model folder. Only denoiser.cc includes LibTorch.
pairdepth_add_library(NAME infer SRCS denoiser.cc denoise_recording.cc
  DEPS pairdepth_nn pairdepth_dataset pairdepth_io pairdepth_util torch opencv_core
       opencv_imgproc)

pairdepth_add_test(FOLDER infer NAME denoiser_test SRCS denoiser_test.cc
  DEPS pairdepth_infer pairdepth_sim)
