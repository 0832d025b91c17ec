# i2x_generate_model(<target> ONNX <model.onnx> [CARD <card.json>]
#                    [NAMESPACE <ns>] [CLASS <name>] [DEPENDS <files>...]
#                    [DIMS <size>=<value>...] [WRITE_ONNX <file.onnx>]
#                    [QUANT <quant_params.json>] [EXTRA_ARGS <i2x-codegen options>...])
# Generates <target>.h / <target>.cc at build time and builds them into the
# static library <target> (include "<target>.h"). Generated code builds with
# the project's warnings as errors. Returns silently when no generator is
# available (a cross build without I2X_HOST_CODEGEN).
# DIMS re-sizes card sizes (e.g. DIMS N_max=64: the model for 64 agents); all
# sizes of one model share one weights blob in a binary. WRITE_ONNX also
# writes the re-sized ONNX file (for peers), as a by-product. QUANT generates
# the fixed-point model from quant/'s parameter file (same API: float Inputs
# quantized at the boundary, float Outputs dequantized).
function(i2x_generate_model target)
  cmake_parse_arguments(A "" "ONNX;CARD;NAMESPACE;CLASS;WRITE_ONNX;QUANT" "DEPENDS;EXTRA_ARGS;DIMS" ${ARGN})
  if(NOT I2X_CODEGEN_COMMAND)
    return()
  endif()
  if(NOT A_NAMESPACE)
    set(A_NAMESPACE "i2x::model")
  endif()
  if(NOT A_CLASS)
    set(A_CLASS "Model")
  endif()
  set(out "${CMAKE_CURRENT_BINARY_DIR}/${target}_generated")
  set(card_args "")
  if(A_CARD)
    set(card_args --card "${A_CARD}")
  endif()
  set(dim_args "")
  foreach(d ${A_DIMS})
    list(APPEND dim_args --dim ${d})
  endforeach()
  set(quant_dep "")
  if(A_QUANT)
    list(APPEND dim_args --quant "${A_QUANT}")
    set(quant_dep "${A_QUANT}")
  endif()
  set(onnx_out "")
  if(A_WRITE_ONNX)
    list(APPEND dim_args --write-onnx "${A_WRITE_ONNX}")
    set(onnx_out "${A_WRITE_ONNX}")
  endif()
  set(generator_dep "")
  if(TARGET i2x-codegen)
    set(generator_dep i2x-codegen)
  else()
    set(generator_dep "${I2X_CODEGEN_COMMAND}")
  endif()
  add_custom_command(
    OUTPUT "${out}/${target}.h" "${out}/${target}.cc"
    COMMAND ${I2X_CODEGEN_COMMAND} --onnx "${A_ONNX}" ${card_args} --out-dir "${out}"
            --name ${target} --namespace ${A_NAMESPACE} --class ${A_CLASS}
            --report "${out}/${target}_report.json" ${dim_args} ${A_EXTRA_ARGS}
    BYPRODUCTS "${out}/${target}_weights.bin" "${out}/${target}_report.json" ${onnx_out}
    DEPENDS "${A_ONNX}" ${A_CARD} ${quant_dep} ${A_DEPENDS} ${generator_dep}
    COMMENT "i2x-codegen ${target}"
    VERBATIM)
  add_library(${target} STATIC "${out}/${target}.cc" "${out}/${target}.h")
  target_include_directories(${target} PUBLIC "${out}")
  target_link_libraries(${target} PUBLIC i2x_kernels)
  i2x_warnings(${target})
endfunction()

# i2x_generate_batch(<target> LIST <list file> SHARDS <n> [DEPENDS ...])
# Many models (lines "name model.onnx [card.json]") into <n> shard sources and
# a registry (batch_registry.h: i2x::generated::batch_models()), built into the
# static library <target>: the conformance suite compiles hundreds of models
# in a few translation units.
function(i2x_generate_batch target)
  cmake_parse_arguments(A "" "LIST;SHARDS" "DEPENDS" ${ARGN})
  if(NOT I2X_CODEGEN_COMMAND)
    return()
  endif()
  set(out "${CMAKE_CURRENT_BINARY_DIR}/${target}_generated")
  set(sources "${out}/batch_registry.cc")
  math(EXPR last "${A_SHARDS} - 1")
  foreach(i RANGE ${last})
    list(APPEND sources "${out}/shard_${i}.cc")
  endforeach()
  set(generator_dep "")
  if(TARGET i2x-codegen)
    set(generator_dep i2x-codegen)
  else()
    set(generator_dep "${I2X_CODEGEN_COMMAND}")
  endif()
  add_custom_command(
    OUTPUT ${sources} "${out}/batch_registry.h"
    COMMAND ${I2X_CODEGEN_COMMAND} --batch "${A_LIST}" --out-dir "${out}" --shards ${A_SHARDS}
    DEPENDS "${A_LIST}" ${A_DEPENDS} ${generator_dep}
    COMMENT "i2x-codegen batch ${target}"
    VERBATIM)
  add_library(${target} STATIC ${sources})
  target_include_directories(${target} PUBLIC "${out}")
  target_link_libraries(${target} PUBLIC i2x_kernels)
  i2x_warnings(${target})
endfunction()
