# The only libraries (with train/ and infer/) that link LibTorch.
pairdepth_add_library(NAME nn SRCS unet.cc temporal_unet.cc losses.cc model_io.cc DEPS torch pairdepth_util opencv_core)

pairdepth_add_test(FOLDER nn NAME unet_test SRCS unet_test.cc DEPS pairdepth_nn)
pairdepth_add_test(FOLDER nn NAME losses_test SRCS losses_test.cc DEPS pairdepth_nn)
pairdepth_add_test(FOLDER nn NAME model_io_test SRCS model_io_test.cc DEPS pairdepth_nn)
pairdepth_add_test(FOLDER nn NAME temporal_unet_test SRCS temporal_unet_test.cc DEPS pairdepth_nn)
