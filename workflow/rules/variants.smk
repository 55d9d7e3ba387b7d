# Ablation variants (config `variants:`): each per-subject stage again under variants/<variant>/,
# run only where the variant changes that stage's settings or an upstream stage's; otherwise the
# default output is shared (pfavatar.variants). The stages' params resolve under {variant}.
#   variants/<variant>/<subject>.json   the variant's evaluation, with the path each stage came from

if VARIANTS:

    wildcard_constraints:
        variant="|".join(VARIANTS),

    use rule controlbooth as controlbooth_variant with:
        output:
            directory("variants/{variant}/controlbooth/{subject}"),
        log:
            "logs/variants/{variant}/controlbooth/{subject}.log",
        benchmark:
            "benchmarks/variants/{variant}/controlbooth/{subject}.tsv"

    use rule bodyfit as bodyfit_variant with:
        output:
            directory("variants/{variant}/bodyfit/{subject}"),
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
        log:
            "logs/variants/{variant}/boothavatar/{subject}.log",
        benchmark:
            "benchmarks/variants/{variant}/boothavatar/{subject}.tsv"

    use rule avatar as avatar_variant with:
        input:
            avatar=routed("boothavatar"),
            prep="prep/{subject}",
            bodyfit=routed("bodyfit"),
            controlbooth=routed("controlbooth"),
            album=synth_album,
        output:
            avatar_report("variants/{variant}/avatar/{subject}", "{subject} ({variant})"),
        log:
            "logs/variants/{variant}/avatar/{subject}.log",
        benchmark:
            "benchmarks/variants/{variant}/avatar/{subject}.tsv"

    use rule evaluate_samples as evaluate_samples_variant with:
        input:
            controlbooth=routed("controlbooth"),
            prep="prep/{subject}",
        output:
            directory("variants/{variant}/evaluate/samples/{subject}"),
        log:
            "logs/variants/{variant}/evaluate_samples/{subject}.log",
        benchmark:
            "benchmarks/variants/{variant}/evaluate_samples/{subject}.tsv"

    use rule evaluate_avatar as evaluate_avatar_variant with:
        input:
            avatar=routed("avatar"),
            prep="prep/{subject}",
            album=synth_album,
        output:
            directory("variants/{variant}/evaluate/avatar/{subject}"),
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
            routes=variant_routes,
        conda:
            "../../envs/pfavatar.yaml"
        log:
            "logs/variants/{variant}/{subject}.log",
        threads: 1
        resources:
            mem_mb=500,
        shell:
            "python -m pfavatar.entry.variant --variant {wildcards.variant} --subject {wildcards.subject}"
            " --routes {params.routes:q} --out {output} --log {log}"
