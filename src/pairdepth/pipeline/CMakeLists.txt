# Multi-stage controllers over the libraries below: the evaluation run of `pairdepth eval`
# with the network methods plugged in, and `pairdepth demo`. No LibTorch header here; the
# network comes in through train/ and infer/.
pairdepth_add_library(NAME pipeline
  SRCS model_methods.cc evaluation.cc demo.cc recon_experiment.cc
  DEPS pairdepth_recon pairdepth_eval pairdepth_infer pairdepth_train pairdepth_dataset pairdepth_align
       pairdepth_sim pairdepth_io pairdepth_util)

pairdepth_add_test(FOLDER pipeline NAME demo_test SRCS demo_test.cc DEPS pairdepth_pipeline)
pairdepth_add_test(FOLDER pipeline NAME recon_experiment_test SRCS recon_experiment_test.cc
                   DEPS pairdepth_pipeline)
