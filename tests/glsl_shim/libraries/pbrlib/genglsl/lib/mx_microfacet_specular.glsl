// Stand-in for MaterialX's lib/mx_microfacet_specular.glsl and the environment functions the
// generator links: the harness evaluates direct lighting only, so the environment is black.
#pragma once
#ifndef M_PI
#define M_PI 3.1415926535897932
#endif
struct FresnelData { float ior; };
inline FresnelData mx_init_fresnel_dielectric(float ior, float, float) { return FresnelData{ior}; }
inline vec3 mx_environment_irradiance(vec3) { return vec3(0.0f); }
inline vec3 mx_environment_radiance(vec3, vec3, vec3, vec2, int, FresnelData) { return vec3(0.0f); }
