<!-- The camera inside a big glass sphere (eta 1.5): inside hits, eta swapped, TIR, eta^2 radiance scaling. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="max_depth" value="5"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="70"/>
        <transform name="to_world">
            <lookat origin="0.3, 0.2, 2.5" target="0, 0, -1" up="0, 1, 0"/>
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
    <shape type="sphere" id="glass_shell">
        <point name="center" x="0" y="0" z="0"/>
        <float name="radius" value="4"/>
        <bsdf type="dielectric"><float name="int_ior" value="1.5"/><float name="ext_ior" value="1.0"/></bsdf>
    </shape>
    <shape type="sphere" id="inner_red">
        <point name="center" x="-1" y="-0.5" z="-1.5"/>
        <float name="radius" value="0.6"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.2, 0.15"/></bsdf>
    </shape>
    <shape type="sphere" id="inner_green">
        <point name="center" x="1.2" y="0.3" z="-2"/>
        <float name="radius" value="0.6"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.7, 0.25"/></bsdf>
    </shape>
    <shape type="rectangle" id="outer_wall">   <!-- z = -7, outside the glass: in shadow -->
        <transform name="to_world"><matrix value="2 0 0 -2   0 1.5 0 1   0 0 1 -7   0 0 0 1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.8, 0.8"/></bsdf>
    </shape>
    <emitter type="point">
        <point name="position" x="0" y="2" z="0.5"/>
        <rgb name="intensity" value="10, 10, 10"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.3, 0.45, 0.7"/>
    </emitter>
</scene>
