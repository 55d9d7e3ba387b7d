# Ablation variants (config `variants:`): each per-subject stage again under variants/<variant>/,
# run only where the variant changes that stage's settings or an upstream stage's; otherwise the
# default output is shared (pfavatar.variants). Targets:
#   variants/<variant>/<subject>.json   the variant's evaluation, with the path each stage came from
from pfavatar import variants as variant_plan

VARIANTS = settings.variant_names(config)


def routed(stage):
    """Input function: `stage`'s output for the wildcards' subject under their variant."""
    return lambda wc: variant_plan.stage_path(config, stage, wc.subject, wc.variant)


def variant_params(stage, subject_scoped=True):
    """The resolved `stage` config under the variant, as JSON (tracked: edits rerun)."""
    return lambda wc: json.dumps(settings.stage_dict(config, stage, wc.subject if subject_scoped else None, wc.variant),
                                 sort_keys=True)


def variant_fit_params(wildcards):
    section = settings.stage_dict(config, "boothavatar", wildcards.subject, wildcards.variant)
    return json.dumps((section.get("album") or {}).get("fit") or {}, sort_keys=True)


if VARIANTS:

    wildcard_constraints:
        variant="|".join(VARIANTS),

    use rule controlbooth as controlbooth_variant with:
        input:
            prep="prep/{subject}",
            priors=subject_priors,
        output:
            directory("variants/{variant}/controlbooth/{subject}"),
        params:
            cfg=variant_params("controlbooth"),
            backend=variant_params("diffusion"),
            body=lambda wc: json.dumps(settings.stage_dict(config, "body"), sort_keys=True),
            priors=lambda wc, input: f"--priors {input.priors}" if input.priors else "",
            root=str(ROOT),
        log:
            "logs/variants/{variant}/controlbooth/{subject}.log",
        benchmark:
            "benchmarks/variants/{variant}/controlbooth/{subject}.tsv"

    use rule bodyfit as bodyfit_variant with:
        output:
            directory("variants/{variant}/bodyfit/{subject}"),
        params:
            cfg=variant_fit_params,
            body=stage_params("body"),
            album=album,
        log:
            "logs/variants/{variant}/bodyfit/{subject}.log",
        benchmark:
            "benchmarks/variants/{variant}/bodyfit/{subject}.tsv"

    use rule boothavatar as boothavatar_variant with:
        input:
            prep="prep/{subject}",
            bodyfit=routed("bodyfit"),
            controlbooth=routed("controlbooth"),
        output:
            directory("variants/{variant}/boothavatar/{subject}"),
        params:
            cfg=variant_params("boothavatar"),
            nerf=variant_params("nerf"),
            body=stage_params("body"),
            backend=variant_params("diffusion"),
            root=str(ROOT),
        log:
            "logs/variants/{variant}/boothavatar/{subject}.log",
        benchmark:
            "benchmarks/variants/{variant}/boothavatar/{subject}.tsv"

    use rule render as render_variant with:
        input:
            avatar=routed("boothavatar"),
            prep="prep/{subject}",
            controlbooth=routed("controlbooth"),
            album=synth_album,
        output:
            avatar_report("variants/{variant}/avatar/{subject}", "{subject} ({variant})"),
        params:
            cfg=variant_params("render"),
            nerf=variant_params("nerf"),
            body=stage_params("body"),
            album=album,
        log:
            "logs/variants/{variant}/render/{subject}.log",
        benchmark:
            "benchmarks/variants/{variant}/render/{subject}.tsv"

    use rule evaluate_samples as evaluate_samples_variant with:
        input:
            controlbooth=routed("controlbooth"),
            prep="prep/{subject}",
        output:
            directory("variants/{variant}/evaluate/samples/{subject}"),
        params:
            cfg=variant_params("evaluate"),
            controlbooth=variant_params("controlbooth"),
            backend=variant_params("diffusion"),
            body=lambda wc: json.dumps(settings.stage_dict(config, "body"), sort_keys=True),
            root=str(ROOT),
        log:
            "logs/variants/{variant}/evaluate_samples/{subject}.log",
        benchmark:
            "benchmarks/variants/{variant}/evaluate_samples/{subject}.tsv"

    use rule evaluate_avatar as evaluate_avatar_variant with:
        input:
            avatar=routed("render"),
            prep="prep/{subject}",
            album=synth_album,
        output:
            directory("variants/{variant}/evaluate/avatar/{subject}"),
        params:
            cfg=variant_params("evaluate"),
            body=stage_params("body"),
            album=album,
            root=str(ROOT),
        log:
            "logs/variants/{variant}/evaluate_avatar/{subject}.log",
        benchmark:
            "benchmarks/variants/{variant}/evaluate_avatar/{subject}.tsv"

    rule variant:
        """One variant of one subject: its two evaluations and where every stage came from."""
        input:
            samples=routed("evaluate_samples"),
            avatar=routed("evaluate_avatar"),
        output:
            "variants/{variant}/{subject}.json",
        params:
            routes=lambda wc: json.dumps({st: variant_plan.stage_path(config, st, wc.subject, wc.variant)
                                          for st in variant_plan.STAGES}),
        log:
            "logs/variants/{variant}/{subject}.log",
        threads: 1
        resources:
            mem_mb=500,
        shell:
            "{PY} pfavatar.entry.variant_record --variant {wildcards.variant} --subject {wildcards.subject}"
            " --routes {params.routes:q} --out {output} --log {log}"
