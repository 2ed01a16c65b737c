// The ABC microfacet BRDF (Low et al. 2012; Chitnis, Sole, Chandran 2024, Eq. 3 with Eqs. 8-10) as a
// MaterialX genglsl closure, the implementation of ND_abc_bsdf (converters/mtlx/abc_bsdf_defs.mtlx).
//
//   f(l, v) = kd / pi + k F(v.h) G S(sqrt(1 - n.h)) / ((n.l)(n.v)),   S(x) = A / (1 + B x^2)^C
//
// k is the convention constant (1 for chitnis2024, 1/pi for loew2012); F is the Cook-Torrance Fresnel
// with g = sqrt(eta^2 + c^2 - 1) (Eq. 8), G the Cook-Torrance shadowing-masking (Eq. 9). 1 - n.h is formed
// as |n x H|^2 / (|H| (|H| + n.H)) with H = l + v, so fits with B ~ 1e6 stay accurate at the peak in
// float. mx_abc_eval is the pure evaluation (1/sr), used as is for direct light; the environment is
// integrated by importance sampling the lobe itself (mx_abc_environment; it reads the environment
// uniforms of MaterialX's FIS and prefiltered methods). The tests compile this file unchanged with a C++
// harness and compare it with brdfx.model.abc.evaluate and the model's directional albedo.

// Include guard: mx_abc_hybrid_bsdf.glsl includes this file, and a shader with both nodes gets it twice (as the implementation of
// ND_abc_bsdf and through that include).
#ifndef MX_ABC_BSDF_GLSL
#define MX_ABC_BSDF_GLSL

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

// The lobe's integral over half-vectors, I = int_0^1 (1 + B u)^-C du with u = 1 - cos(theta_h), in closed
// form: I = log(1 + B) / B * (e^a - 1) / a, a = (1 - C) log(1 + B) (the log form at C = 1).
float mx_abc_lobe_integral(float B, float C)
{
    float logB = log(1.0 + B);
    float a = (1.0 - C) * logB;
    float e = abs(a) < 1e-3 ? 1.0 + 0.5 * a * (1.0 + a / 3.0) : (exp(a) - 1.0) / a;
    return logB / B * e;
}

// Inverse of the lobe's CDF in u: the u below which a fraction xi of I lies, from
// log(1 + B u) = log(1 + xi (e^a - 1)) / (1 - C) (= xi log(1 + B) at C = 1).
float mx_abc_sample_u(float xi, float B, float C)
{
    float logB = log(1.0 + B);
    float a = (1.0 - C) * logB;
    float q = abs(a) < 1e-3 ? xi * logB * (1.0 + 0.5 * a * (1.0 - xi)) : log(1.0 + xi * (exp(a) - 1.0)) / (1.0 - C);
    return min((exp(q) - 1.0) / B, 1.0);
}

// One sample of the lobe for the environment integrals (mx_abc_environment here, the hybrid's in
// mx_abc_hybrid_bsdf.glsl): the half vector h drawn at the point Xi with density (1 + B u)^-C / (2 pi I)
// (u = 1 - n.h, azimuth uniform; Vt is v in the tangent frame X, Y, N), l = reflect(-v, h) in world space, the
// mip level of its solid angle (pdf(l) = D / (2 pi I 4 v.h)), h's sin(theta_h) and v.h, and the weight
// F G (v.h), 0 where l is below the horizon. u is formed without 1 - n.h cancellation, so B ~ 1e7 keeps its
// width in float.
struct AbcFrame
{
    vec3 X;
    vec3 Y;
    vec3 N;
    vec3 Vt;      // V in the frame (X, Y, N)
    float NdotV;  // clamped to [eps, 1]
};

// A tangent frame around the normal N (any tangent: the model is isotropic) and the view direction in it.
AbcFrame mx_abc_frame(vec3 N, vec3 V)
{
    AbcFrame f;
    f.N = N;
    f.X = normalize(cross(abs(N.z) < 0.999 ? vec3(0.0, 0.0, 1.0) : vec3(1.0, 0.0, 0.0), N));
    f.Y = cross(N, f.X);
    f.Vt = vec3(dot(V, f.X), dot(V, f.Y), dot(V, N));
    f.NdotV = clamp(f.Vt.z, M_FLOAT_EPS, 1.0);
    return f;
}

struct AbcLobeSample
{
    vec3 L;
    float lod;
    float sinThetaH;
    float VdotH;
    float weight;
};

AbcLobeSample mx_abc_lobe_sample(vec2 Xi, int samples, AbcFrame f, float B, float C, float eta, float I)
{
    AbcLobeSample s;
    float u = mx_abc_sample_u(Xi.x, B, C);
    float phi = 2.0 * M_PI * Xi.y;
    s.sinThetaH = sqrt(u * (2.0 - u));
    vec3 H = vec3(s.sinThetaH * cos(phi), s.sinThetaH * sin(phi), 1.0 - u);
    s.VdotH = dot(f.Vt, H);
    vec3 L = 2.0 * s.VdotH * H - f.Vt;
    s.L = f.X * L.x + f.Y * L.y + f.N * L.z;
    s.lod = 0.0;
    s.weight = 0.0;
    if (L.z > 0.0 && s.VdotH > 0.0)
    {
        float g2 = 2.0 * H.z / s.VdotH;
        float G = min(1.0, min(g2 * f.NdotV, g2 * L.z));
        float pdf = pow(1.0 + B * u, -C) / (8.0 * M_PI * I * s.VdotH);
        s.lod = mx_latlong_compute_lod(s.L, pdf, float($envRadianceMips - 1), samples);
        s.weight = mx_abc_fresnel(s.VdotH, eta) * G * s.VdotH;
    }
    return s;
}

// Environment light reflected by the ABC lobe, by filtered importance sampling of the lobe itself
// (mx_abc_lobe_sample): the lobe cancels against the density, so each sample weighs k A 8 pi I F G (v.h) / (n.v)
// times the environment radiance from l, looked up at the mip level of its solid angle. Under a uniform
// environment this is the lobe's directional albedo; it holds for any B.
vec3 mx_abc_environment(vec3 N, vec3 V, vec3 A, float B, float C, float eta, float k)
{
    AbcFrame f = mx_abc_frame(N, V);
    float I = mx_abc_lobe_integral(B, C);
    int samples = $envRadianceSamples;
    vec3 radiance = vec3(0.0);
    for (int i = 0; i < samples; i++)
    {
        vec2 Xi = mx_spherical_fibonacci(i, samples);
        AbcLobeSample s = mx_abc_lobe_sample(Xi, samples, f, B, C, eta, I);
        if (s.weight > 0.0)
        {
            radiance += mx_latlong_map_lookup(s.L, $envMatrix, s.lod, $envRadiance) * s.weight;
        }
    }
    return samples == 0 ? vec3(0.0) : A * (8.0 * M_PI * I * k / (f.NdotV * float(samples))) * radiance * $envLightIntensity;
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
        // Image-based lighting: the diffuse term exactly (albedo kd), the lobe sampled as itself.
        bsdf.response = kd * mx_environment_irradiance(N) + mx_abc_environment(N, V, A, B, C, eta, k);
    }
}

#endif // MX_ABC_BSDF_GLSL
