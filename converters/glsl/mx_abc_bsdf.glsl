// The ABC microfacet BRDF (Low et al. 2012; Chitnis, Sole, Chandran 2024, Eq. 3 with Eqs. 8-10) as a
// MaterialX genglsl closure, the implementation of ND_abc_bsdf (converters/mtlx/abc_bsdf_defs.mtlx).
//
//   f(l, v) = kd / pi + k F(v.h) G S(sqrt(1 - n.h)) / ((n.l)(n.v)),   S(x) = A / (1 + B x^2)^C
//
// k is the convention constant (1 for chitnis2024, 1/pi for loew2012); F is the Cook-Torrance Fresnel
// with g = sqrt(eta^2 + c^2 - 1) (Eq. 8), G the Cook-Torrance shadowing-masking (Eq. 9). 1 - n.h is formed
// as |n x H|^2 / (|H| (|H| + n.H)) with H = l + v, so fits with B ~ 1e6 stay accurate at the peak in
// float. mx_abc_eval is the pure evaluation (1/sr); the tests compile this file unchanged with a C++
// harness and compare it with brdfx.abc_model.evaluate.

#include "libraries/pbrlib/genglsl/lib/mx_closure_type.glsl"
#include "libraries/pbrlib/genglsl/lib/mx_microfacet_specular.glsl"

float mx_abc_fresnel(float c, float eta)
{
    c = clamp(c, 0.0, 1.0);
    float g = sqrt(max(eta * eta + c * c - 1.0, 0.0));
    float gpc = g + c;
    float gmc = g - c;
    float a = c * gpc - 1.0;
    float b = c * gmc + 1.0;
    float r = gmc / gpc;
    float s = a / b;
    return 0.5 * r * r * (1.0 + s * s);
}

vec3 mx_abc_eval(vec3 N, vec3 L, vec3 V, vec3 kd, vec3 A, float B, float C, float eta, float k)
{
    float NdotL = dot(N, L);
    float NdotV = dot(N, V);
    if (NdotL <= 0.0 || NdotV <= 0.0)
    {
        return vec3(0.0);
    }
    vec3 H = L + V;
    float lenH = length(H);
    float NdotHu = dot(N, H);
    vec3 NxH = cross(N, H);
    float oneMinusNdotH = dot(NxH, NxH) / (lenH * max(lenH + NdotHu, 1e-30));
    float NdotH = NdotHu / lenH;
    float VdotH = dot(V, H) / lenH;
    float F = mx_abc_fresnel(VdotH, eta);
    float g2 = 2.0 * NdotH / max(VdotH, 1e-30);
    float G = min(1.0, min(g2 * NdotV, g2 * NdotL));
    float lobe = k * F * G / (NdotL * NdotV) / pow(1.0 + B * oneMinusNdotH, C);
    return kd * 0.31830988618379067 + A * lobe;
}

// GGX alpha with the same half-maximum width as the ABC lobe: (1 + B x^2)^C = 2 at
// x^2 = 1 - cos(theta_h) ~ theta_h^2 / 2, and GGX falls to half at theta_h = alpha sqrt(sqrt(2) - 1).
float mx_abc_equivalent_alpha(float B, float C)
{
    float thetaHalf = sqrt(2.0 * (pow(2.0, 1.0 / max(C, 1e-6)) - 1.0) / max(B, 1e-6));
    return clamp(thetaHalf / 0.6435942529, 0.001, 1.0);
}

void mx_abc_bsdf(ClosureData closureData, vec3 kd, vec3 A, float B, float C, float eta, float k, vec3 N, inout BSDF bsdf)
{
    vec3 V = closureData.V;
    vec3 L = closureData.L;
    bsdf.throughput = vec3(0.0);
    if (closureData.closureType == CLOSURE_TYPE_REFLECTION)
    {
        bsdf.response = mx_abc_eval(N, L, V, kd, A, B, C, eta, k) * max(dot(N, L), 0.0) * closureData.occlusion;
    }
    else if (closureData.closureType == CLOSURE_TYPE_INDIRECT)
    {
        // Image-based lighting: the diffuse term exactly (albedo kd) and the lobe through the
        // prefiltered environment of the equivalent GGX lobe, scaled to the ABC peak height.
        float alpha = mx_abc_equivalent_alpha(B, C);
        FresnelData fd = mx_init_fresnel_dielectric(eta, 0.0, 1.0);
        vec3 tint = A * (4.0 * M_PI * alpha * alpha * k);
        vec3 X = normalize(cross(N, abs(N.z) < 0.999 ? vec3(0.0, 0.0, 1.0) : vec3(1.0, 0.0, 0.0)));
        bsdf.response = kd * mx_environment_irradiance(N)
                      + tint * mx_environment_radiance(N, V, X, vec2(alpha), 0, fd);
    }
}
