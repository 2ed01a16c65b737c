// Stand-in for MaterialX's lib/mx_closure_type.glsl in the C++ harness (same names and fields).
#pragma once
#define CLOSURE_TYPE_DEFAULT 0
#define CLOSURE_TYPE_REFLECTION 1
#define CLOSURE_TYPE_TRANSMISSION 2
#define CLOSURE_TYPE_INDIRECT 3
#define CLOSURE_TYPE_EMISSION 4

struct ClosureData {
    int closureType;
    vec3 L;
    vec3 V;
    vec3 N;
    vec3 P;
    float occlusion;
};

struct BSDFData {
    vec3 response;
    vec3 throughput;
};
typedef BSDFData& BSDF;  // GLSL passes 'inout BSDF bsdf' by reference
