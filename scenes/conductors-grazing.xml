<!-- Gold, aluminium and chromium (RGB eta/k) at grazing angles under a constant environment. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="max_depth" value="5"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 0.25, 5" target="0, 0.1, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <rfilter type="box"/>
            <string name="component_format" value="float32"/>
        </film>
    </sensor>
    <bsdf type="diffuse" id="stripe_light"><rgb name="reflectance" value="0.85, 0.85, 0.8"/></bsdf>
    <bsdf type="diffuse" id="stripe_dark"><rgb name="reflectance" value="0.1, 0.15, 0.5"/></bsdf>
    <shape type="rectangle" id="aluminium_floor">   <!-- y = -0.5, normal +y, a mirror seen at 80-90 degrees -->
        <transform name="to_world"><matrix value="6 0 0 0   0 0 1 -0.5   0 -8 0 -2   0 0 0 1"/></transform>
        <bsdf type="conductor">   <!-- aluminium, RGB eta/k used verbatim -->
            <string name="material" value="none"/>
            <rgb name="eta" value="1.65746, 0.880369, 0.521229"/>
            <rgb name="k" value="9.22387, 6.26952, 4.837"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="wall_stripe0">
        <transform name="to_world"><matrix value="0.5 0 0 -5.5   0 1.75 0 1.25   0 0 1 -8   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="wall_stripe1">
        <transform name="to_world"><matrix value="0.5 0 0 -4.5   0 1.75 0 1.25   0 0 1 -8   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="wall_stripe2">
        <transform name="to_world"><matrix value="0.5 0 0 -3.5   0 1.75 0 1.25   0 0 1 -8   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="wall_stripe3">
        <transform name="to_world"><matrix value="0.5 0 0 -2.5   0 1.75 0 1.25   0 0 1 -8   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="wall_stripe4">
        <transform name="to_world"><matrix value="0.5 0 0 -1.5   0 1.75 0 1.25   0 0 1 -8   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="wall_stripe5">
        <transform name="to_world"><matrix value="0.5 0 0 -0.5   0 1.75 0 1.25   0 0 1 -8   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="wall_stripe6">
        <transform name="to_world"><matrix value="0.5 0 0 0.5   0 1.75 0 1.25   0 0 1 -8   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="wall_stripe7">
        <transform name="to_world"><matrix value="0.5 0 0 1.5   0 1.75 0 1.25   0 0 1 -8   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="wall_stripe8">
        <transform name="to_world"><matrix value="0.5 0 0 2.5   0 1.75 0 1.25   0 0 1 -8   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="wall_stripe9">
        <transform name="to_world"><matrix value="0.5 0 0 3.5   0 1.75 0 1.25   0 0 1 -8   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="wall_stripe10">
        <transform name="to_world"><matrix value="0.5 0 0 4.5   0 1.75 0 1.25   0 0 1 -8   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="wall_stripe11">
        <transform name="to_world"><matrix value="0.5 0 0 5.5   0 1.75 0 1.25   0 0 1 -8   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="sphere" id="gold_sphere">
        <point name="center" x="-1.6" y="0.3" z="-0.5"/>
        <float name="radius" value="0.75"/>
        <bsdf type="conductor">   <!-- gold, RGB eta/k used verbatim -->
            <string name="material" value="none"/>
            <rgb name="eta" value="0.143119, 0.374957, 1.44248"/>
            <rgb name="k" value="3.98316, 2.38572, 1.60322"/>
        </bsdf>
    </shape>
    <shape type="sphere" id="chromium_sphere">
        <point name="center" x="0" y="0.3" z="-1"/>
        <float name="radius" value="0.75"/>
        <bsdf type="conductor">   <!-- chromium, RGB eta/k used verbatim -->
            <string name="material" value="none"/>
            <rgb name="eta" value="4.36968, 2.9167, 1.6547"/>
            <rgb name="k" value="5.20643, 4.23136, 3.75495"/>
        </bsdf>
    </shape>
    <shape type="sphere" id="aluminium_sphere">
        <point name="center" x="1.6" y="0.3" z="-0.5"/>
        <float name="radius" value="0.75"/>
        <bsdf type="conductor">   <!-- aluminium, RGB eta/k used verbatim -->
            <string name="material" value="none"/>
            <rgb name="eta" value="1.65746, 0.880369, 0.521229"/>
            <rgb name="k" value="9.22387, 6.26952, 4.837"/>
        </bsdf>
    </shape>
    <emitter type="point">
        <point name="position" x="0" y="4" z="2"/>
        <rgb name="intensity" value="40, 40, 40"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="-4" y="2" z="-4"/>
        <rgb name="intensity" value="20, 18, 15"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.8, 0.85, 1.0"/>
    </emitter>
</scene>
