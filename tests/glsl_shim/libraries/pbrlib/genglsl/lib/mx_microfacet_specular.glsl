// Stand-in for MaterialX's lib/mx_microfacet_specular.glsl and the environment the generator links: a uniform
// white environment of radiance 1 (what tests/mtlx_render.py renders under), sampled $envRadianceSamples
// times (the harness sets it), and MaterialX's Fibonacci point set.
#pragma once
#ifndef M_PI
#define M_PI 3.1415926535897932
#endif
#define M_FLOAT_EPS 1e-8f
struct mat4 {};
struct sampler2D {};
inline int $envRadianceSamples = 1024;
inline int $envRadianceMips = 1;
inline float $envLightIntensity = 1.0f;
inline mat4 $envMatrix;
inline sampler2D $envRadiance;
inline vec3 mx_environment_irradiance(vec3) { return vec3(1.0f); }
inline float mx_latlong_compute_lod(vec3, float, float, int) { return 0.0f; }
inline vec3 mx_latlong_map_lookup(vec3, mat4, float, sampler2D) { return vec3(1.0f); }
inline vec2 mx_spherical_fibonacci(int i, int n) {
    float g = (float(i) + 1.0f) * 1.6180339887498948f;
    return vec2((float(i) + 0.5f) / float(n), g - __builtin_floorf(g));
}
