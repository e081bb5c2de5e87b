<!-- Diffuse sheets seen from their back side, lit from the viewer side: twosided is lit, plain diffuse is black. -->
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
            <lookat origin="0, 0.5, 4" target="0, 0, 0" up="0, 1, 0"/>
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
    <bsdf type="diffuse" id="floor_grey"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf>
    <shape type="rectangle" id="floor">   <!-- y = -1, normal +y -->
        <transform name="to_world"><matrix value="4 0 0 0   0 0 1 -1   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="floor_grey"/>
    </shape>
    <shape type="rectangle" id="twosided_sheet">   <!-- normal -z: away from the camera -->
        <transform name="to_world"><matrix value="-0.9 0 0 -1.1   0 1 0 0.2   0 0 -1 -0.5   0 0 0 1"/></transform>
        <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.9, 0.6, 0.2"/></bsdf></bsdf>
    </shape>
    <shape type="rectangle" id="onesided_sheet">   <!-- normal -z: away from the camera, so black from here -->
        <transform name="to_world"><matrix value="-0.9 0 0 1.1   0 1 0 0.2   0 0 -1 -0.5   0 0 0 1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.9, 0.6, 0.2"/></bsdf>
    </shape>
    <emitter type="point">
        <point name="position" x="0" y="2" z="3"/>
        <rgb name="intensity" value="15, 15, 15"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="0" y="1" z="-3"/>
        <rgb name="intensity" value="15, 15, 15"/>
    </emitter>
</scene>
