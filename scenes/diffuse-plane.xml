<!-- Analytic check: a diffuse plane under a point light, L = rho/pi * I * cos(theta) / d^2 in closed form. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="max_depth" value="5"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world">
            <lookat origin="0, 0, 0" target="0, 0, -1" up="0, 1, 0"/>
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
    <shape type="rectangle" id="plane">   <!-- z = -5, normal +z -->
        <transform name="to_world"><matrix value="10 0 0 0   0 10 0 0   0 0 1 -5   0 0 0 1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.5, 0.2"/></bsdf>
    </shape>
    <emitter type="point">
        <point name="position" x="1" y="2" z="-2"/>
        <rgb name="intensity" value="30, 20, 10"/>
    </emitter>
</scene>
